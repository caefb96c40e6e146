// HTTP connection handling in Boost.Beast's shape: each async step a DoX()/OnX() pair on the
// connection's strand. Timeouts use a timer of our own (a tcp_stream expiry would close the
// socket before a 408 could be sent).
#include "http_session.h"

#include "server.h"
#include "websocket_session.h"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/websocket.hpp>

#include <iostream>

namespace bleedsim::server {
namespace beast = boost::beast;

namespace {
// The request to answer when none could be read: HTTP/1.1, and the connection closes after.
Request Unparsed() {
  Request req;
  req.version(11);
  req.keep_alive(false);
  return req;
}
}  // namespace

HttpSession::HttpSession(boost::asio::ip::tcp::socket&& socket, Server& server)
    : stream_(std::move(socket)), timer_(stream_.get_executor()), server_(server) {
  beast::error_code ec;
  const auto ep = stream_.socket().remote_endpoint(ec);
  if (!ec) remote_ = ep.address().to_string() + ":" + std::to_string(ep.port());
  ++server_.metrics.connections;
}

HttpSession::~HttpSession() { --server_.metrics.connections; }

void HttpSession::Run() {
  boost::asio::dispatch(stream_.get_executor(),
                        beast::bind_front_handler(&HttpSession::DoReadHeader, shared_from_this(), true));
}

void HttpSession::Arm(int seconds, bool respond_408) {
  timed_out_ = false;
  respond_408_ = respond_408;
  timer_.expires_after(std::chrono::seconds(seconds));
  timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
    if (ec) return;  // cancelled: the read finished in time
    self->timed_out_ = true;
    beast::error_code ignored;
    self->stream_.socket().cancel(ignored);
  });
}

void HttpSession::DoReadHeader(bool first) {
  parser_.emplace();
  parser_->header_limit(static_cast<std::uint32_t>(server_.options.header_limit));
  const auto& o = server_.options;
  // The route's own limit is set once the header names the route.
  parser_->body_limit(std::max(o.body_limit, o.mesh_limit));
  // The first request has the header timeout; a kept-alive connection waits up to the idle timeout.
  Arm(first || buffer_.size() > 0 ? o.header_timeout_s : o.idle_timeout_s, first);
  http::async_read_header(stream_, buffer_, *parser_,
                          beast::bind_front_handler(&HttpSession::OnReadHeader, shared_from_this()));
}

void HttpSession::OnReadHeader(beast::error_code ec, std::size_t) {
  timer_.cancel();
  const auto& o = server_.options;
  if (ec == http::error::end_of_stream || ec == boost::asio::error::connection_reset) return DoClose();
  if (timed_out_) {
    // Silence on an idle connection is no error; a header begun and not finished is.
    if (buffer_.size() == 0 && !parser_->got_some()) return DoClose();
    return Send(ProblemResponse(Unparsed(), 408, "the request header did not arrive within " +
                                                std::to_string(o.header_timeout_s) + " s"));
  }
  if (ec) {
    if (ec == http::error::header_limit) {
      return Send(ProblemResponse(Unparsed(), 431, "the request header exceeds " + std::to_string(o.header_limit) +
                                                  " bytes (--header-limit)"));
    }
    return Send(ProblemResponse(Unparsed(), 400, "a malformed HTTP request: " + ec.message()));
  }
  auto& req = parser_->get();
  started_ = std::chrono::steady_clock::now();
  if (beast::websocket::is_upgrade(req)) {
    std::optional<Response> refusal;
    StreamFormat format;
    bool lossless = false;
    auto session = server_.routes.StreamTarget(req, refusal, format, lossless);
    if (!session) {
      refusal->keep_alive(false);
      return Send(std::move(*refusal));
    }
    LogRequest(remote_, req, "/api/v1/sessions/{id}/stream", 101, 0, 0.0);
    server_.metrics.CountRequest("/api/v1/sessions/{id}/stream", "GET", 101);
    const bool authorized = server_.routes.Authorized(req);
    auto ws = std::make_shared<WebsocketSession>(stream_.release_socket(), server_, session, format, lossless,
                                                 authorized);
    return ws->Run(parser_->release(), std::move(buffer_));
  }
  const std::string target(req.target());
  const bool upload = target.rfind("/api/v1/meshes", 0) == 0;
  const std::size_t limit = upload ? o.mesh_limit : o.body_limit;
  parser_->body_limit(limit);
  if (parser_->content_length() && *parser_->content_length() > limit) {
    req.keep_alive(false);
    return Send(ProblemResponse(req, 413, "the body of " + std::to_string(*parser_->content_length()) +
                                              " bytes exceeds " + std::to_string(limit) + " bytes" +
                                              (upload ? " (--mesh-limit)" : " (--body-limit)")));
  }
  if (parser_->is_done()) return Answer();
  Arm(o.body_timeout_s, true);
  http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpSession::OnReadBody, shared_from_this()));
}

void HttpSession::OnReadBody(beast::error_code ec, std::size_t) {
  timer_.cancel();
  auto& req = parser_->get();
  if (timed_out_ || ec) {
    req.keep_alive(false);
    if (timed_out_) {
      return Send(ProblemResponse(req, 408, "the request body did not arrive within " +
                                                std::to_string(server_.options.body_timeout_s) + " s"));
    }
    if (ec == http::error::body_limit) {
      return Send(ProblemResponse(req, 413, "the body exceeds the limit of this route (--body-limit, --mesh-limit)"));
    }
    if (ec == http::error::end_of_stream || ec == boost::asio::error::connection_reset) return DoClose();
    return Send(ProblemResponse(req, 400, "a malformed HTTP body: " + ec.message()));
  }
  Answer();
}

void HttpSession::Answer() {
  auto req = std::make_shared<Request>(parser_->release());
  const std::string& origin = server_.options.cors_origin;
  if (!origin.empty() && req->method() == http::verb::options) {
    // A CORS preflight, answered only for the one origin the server was told to allow.
    Response res{http::status::no_content, req->version()};
    res.set(http::field::access_control_allow_origin, origin);
    res.set(http::field::access_control_allow_methods, "GET, POST, PATCH, DELETE");
    res.set(http::field::access_control_allow_headers, "Authorization, Content-Type");
    res.set(http::field::access_control_max_age, "600");
    res.keep_alive(req->keep_alive());
    res.prepare_payload();
    LogRequest(remote_, *req, "preflight", 204, 0, 0.0);
    return Send(std::move(res));
  }
  auto route = std::make_shared<std::string>();
  auto self = shared_from_this();
  auto respond = [self, req, route](Response res) {
    // The answer may come from a worker: back onto this connection's strand.
    boost::asio::post(self->stream_.get_executor(), [self, req, route, res = std::move(res)]() mutable {
      self->server_.metrics.CountRequest(route->empty() ? "unmatched" : *route, std::string(req->method_string()),
                                         static_cast<int>(res.result_int()));
      LogRequest(self->remote_, *req, *route, static_cast<int>(res.result_int()), res.body().size(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - self->started_).count());
      if (req->method() == http::verb::head) {
        const std::size_t length = res.body().size();
        res.body().clear();
        res.content_length(length);  // HEAD: the header GET would send, no body
      }
      if (!self->server_.options.cors_origin.empty()) {
        res.set(http::field::access_control_allow_origin, self->server_.options.cors_origin);
        res.set(http::field::vary, "Origin");
      }
      self->Send(std::move(res));
    });
  };
  server_.routes.Handle(*req, *route, std::move(respond));
}

void HttpSession::Send(Response res) {
  const bool keep_alive = res.keep_alive();
  auto sp = std::make_shared<Response>(std::move(res));
  http::async_write(stream_, *sp, [self = shared_from_this(), sp, keep_alive](beast::error_code ec, std::size_t n) {
    self->OnWrite(keep_alive, ec, n);
  });
}

void HttpSession::OnWrite(bool keep_alive, beast::error_code ec, std::size_t) {
  if (ec || !keep_alive) return DoClose();
  DoReadHeader(false);
}

void HttpSession::DoClose() {
  beast::error_code ec;
  stream_.socket().shutdown(boost::asio::ip::tcp::socket::shutdown_send, ec);
}

}  // namespace bleedsim::server
