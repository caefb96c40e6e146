// WebSocket streams in Boost.Beast's shape: a strand per connection, one outstanding write.
#include "websocket_session.h"

#include "log.h"
#include "server.h"
#include "wire.h"

#include <bleedsim/errors.h>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <cerrno>
#include <cstring>
#include <mutex>

namespace bleedsim::server {
namespace beast = boost::beast;
namespace websocket = beast::websocket;

namespace {

// Bytes of a stream that may wait unsent in the kernel. Left alone, Linux grows a socket's send
// buffer to megabytes; a reader slower than the frame rate then reads frames seconds old, and a
// deletion's 410 waits behind them. Held this low, a write completes once all but this much of
// it has left the server, and the frame queue above (the newest wins) does the skipping. Bytes
// sent and not yet acknowledged are not counted, so a long, fast link still fills its window.
constexpr int kUnsentLowWater = 64 * 1024;

}  // namespace

WebsocketSession::WebsocketSession(boost::asio::ip::tcp::socket&& socket, Server& server,
                                   std::shared_ptr<Session> session, StreamFormat format, bool lossless,
                                   bool authorized)
    : ws_(std::move(socket)), server_(server), session_(std::move(session)), format_(format), lossless_(lossless),
      authorized_(authorized) {
  ++server_.metrics.viewers;
}

WebsocketSession::~WebsocketSession() {
  --server_.metrics.viewers;
  session_->RemoveViewer(this);
  if (lossless_) server_.registry.Resume(session_);  // the session may be waiting for this viewer
}

void WebsocketSession::Run(Request req, beast::flat_buffer buffer) {
  buffer_ = std::move(buffer);
  auto& socket = beast::get_lowest_layer(ws_).socket();
  // Best effort: without the option the stream still works, with more stale frames for a slow
  // reader. Said once, not for every stream.
  if (::setsockopt(socket.native_handle(), IPPROTO_TCP, TCP_NOTSENT_LOWAT, &kUnsentLowWater,
                   sizeof kUnsentLowWater) != 0) {
    static std::once_flag said;
    std::call_once(said, [err = errno] {
      LogEvent({{"event", "stream_option_failed"}, {"option", "TCP_NOTSENT_LOWAT"}, {"error", std::strerror(err)}});
    });
  }
  beast::get_lowest_layer(ws_).expires_never();
  auto timeouts = websocket::stream_base::timeout::suggested(beast::role_type::server);
  timeouts.idle_timeout = std::chrono::seconds(std::max(server_.options.idle_timeout_s, 10));
  timeouts.keep_alive_pings = true;  // a live viewer answers pings; a dead one is dropped
  ws_.set_option(timeouts);
  websocket::permessage_deflate pmd;
  pmd.server_enable = true;
  pmd.client_enable = true;
  pmd.msg_size_threshold = 256;
  pmd.compLevel = 6;  // zlib's default: within 1 % of level 9 on meshopt frames, at less CPU
  pmd.memLevel = 8;   // Beast's default of 4 costs ratio
  ws_.set_option(pmd);
  ws_.read_message_max(server_.options.message_limit);
  ws_.binary(true);
  ws_.set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(beast::http::field::server, "bleedsim-server"); }));
  ws_.async_accept(req, beast::bind_front_handler(&WebsocketSession::OnAccept, shared_from_this()));
}

void WebsocketSession::OnAccept(beast::error_code ec) {
  if (ec) return;
  accepted_ = true;
  {
    std::lock_guard lock(server_.streams_mu);
    std::erase_if(server_.streams, [](const auto& w) { return w.expired(); });
    server_.streams.push_back(weak_from_this());
  }
  server_.registry.Watch(session_, shared_from_this());
  DoRead();
  DoWrite();
}

void WebsocketSession::DoRead() {
  ws_.async_read(buffer_, beast::bind_front_handler(&WebsocketSession::OnRead, shared_from_this()));
}

void WebsocketSession::OnRead(beast::error_code ec, std::size_t) {
  if (ec) return;  // closed, timed out, or a message over the limit (Beast closes with 1009)
  const std::string bytes = beast::buffers_to_string(buffer_.data());
  buffer_.consume(buffer_.size());
  try {
    Command(bytes);
  } catch (const std::exception& e) {
    // Nothing a client sends may escape into the I/O loop.
    SendControl(std::make_shared<const std::string>(EncodeProblemMessage(500, "Internal Server Error", e.what())));
  }
  DoRead();
}

void WebsocketSession::Command(const std::string& bytes) {
  auto self = shared_from_this();
  auto reply = [self](Reply r) {
    if (r.status < 400) return;  // the registry broadcasts the new state to every viewer
    const std::string title = r.body.value("title", std::string("Error"));
    std::string detail = r.body.value("detail", std::string());
    if (r.body.contains("pointer")) detail += " (at " + r.body["pointer"].get<std::string>() + ")";
    self->SendControl(std::make_shared<const std::string>(EncodeProblemMessage(r.status, title, detail)));
  };
  if (!ws_.got_binary()) {
    return reply(ProblemReply(400, "control messages are binary bleedsim.wire.ClientMessage protobufs"));
  }
  ClientCommand c;
  try {
    c = DecodeClientMessage(bytes);
  } catch (const InputError& e) {
    return reply(ProblemReply(400, e.what()));
  }
  if (!authorized_) {
    return reply(ProblemReply(401, "this server needs a token to control a session: open the stream with "
                                   "?access_token=<token> or an Authorization header"));
  }
  auto& reg = server_.registry;
  switch (c.kind) {
    case ClientCommand::Kind::kRun: return reg.Run(session_, c.body, reply);
    case ClientCommand::Kind::kPause: return reg.Pause(session_, reply);
    case ClientCommand::Kind::kWound: return reg.AddWound(session_, c.body, reply);
    case ClientCommand::Kind::kPatch: return reg.Patch(session_, c.body, reply);
  }
}

void WebsocketSession::SendFrame(std::shared_ptr<const std::string> message) {
  ++backlog_;
  boost::asio::post(ws_.get_executor(), [self = shared_from_this(), m = std::move(message)]() mutable {
    if (!self->lossless_ && !self->frames_.empty()) {
      ++self->server_.metrics.frames_dropped;  // never sent: the newest wins
      self->frames_.clear();
      --self->backlog_;
    }
    self->frames_.push_back(std::move(m));
    self->DoWrite();
  });
}

void WebsocketSession::SendControl(std::shared_ptr<const std::string> message) {
  boost::asio::post(ws_.get_executor(), [self = shared_from_this(), m = std::move(message)]() mutable {
    if (self->control_.size() >= kMaxControlQueue) {
      // A reader this far behind is not reading: drop the connection, not the message.
      return self->DoClose(websocket::close_code::policy_error);
    }
    self->control_.push_back(std::move(m));
    self->DoWrite();
  });
}

void WebsocketSession::Finish() {
  boost::asio::post(ws_.get_executor(), [self = shared_from_this()] {
    self->finish_ = true;
    self->DoWrite();
  });
}

void WebsocketSession::GoAway() {
  boost::asio::post(ws_.get_executor(), [self = shared_from_this()] { self->DoClose(websocket::close_code::going_away); });
}

void WebsocketSession::DoWrite() {
  if (!accepted_ || in_flight_ || closing_) return;
  if (!control_.empty()) {
    in_flight_ = std::move(control_.front());
    control_.pop_front();
    in_flight_is_frame_ = false;
  } else if (!frames_.empty()) {
    in_flight_ = std::move(frames_.front());
    frames_.pop_front();
    in_flight_is_frame_ = true;
  } else {
    if (finish_) DoClose(websocket::close_code::normal);
    return;
  }
  ws_.async_write(boost::asio::buffer(*in_flight_),
                  beast::bind_front_handler(&WebsocketSession::OnWrite, shared_from_this()));
}

void WebsocketSession::OnWrite(beast::error_code ec, std::size_t bytes) {
  if (ec) {
    in_flight_.reset();
    closing_ = true;
    return;
  }
  server_.metrics.bytes_sent += bytes;
  if (in_flight_is_frame_) {
    ++server_.metrics.frames_sent;
    if (--backlog_ < Viewer::kLosslessWindow && lossless_) server_.registry.Resume(session_);
  }
  in_flight_.reset();
  if (close_after_write_) {
    return ws_.async_close(*close_after_write_, [self = shared_from_this()](beast::error_code) {});
  }
  DoWrite();
}

void WebsocketSession::DoClose(websocket::close_code code) {
  if (closing_ || !accepted_) return;
  closing_ = true;
  if (in_flight_) {
    // The close frame follows the write in progress; a reader that never takes that write is
    // cut off when the server stops.
    close_after_write_ = code;
    return;
  }
  ws_.async_close(code, [self = shared_from_this()](beast::error_code) {});
}

}  // namespace bleedsim::server
