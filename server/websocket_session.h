// One viewer's WebSocket on /api/v1/sessions/{id}/stream: binary protobuf ServerMessages out,
// ClientMessages (run, pause, wound, patch) in. One write is outstanding at a time; control
// messages queue in order, frames do not: a frame not yet sent is replaced by a newer one.
#pragma once

#include "routes.h"
#include "session.h"

#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <atomic>
#include <deque>
#include <memory>
#include <optional>

namespace bleedsim::server {

struct Server;

class WebsocketSession : public Viewer, public std::enable_shared_from_this<WebsocketSession> {
 public:
  /// @brief Control messages a slow reader may have waiting before it is disconnected.
  static constexpr std::size_t kMaxControlQueue = 256;

  WebsocketSession(boost::asio::ip::tcp::socket&& socket, Server& server, std::shared_ptr<Session> session,
                   StreamFormat format, bool lossless, bool authorized);
  ~WebsocketSession() override;
  /// @brief Accepts the upgrade `req` (read with the bytes in `buffer` after it).
  void Run(Request req, boost::beast::flat_buffer buffer);

  StreamFormat Format() const override { return format_; }
  bool Lossless() const override { return lossless_; }
  std::size_t Backlog() const override { return backlog_.load(); }
  void SendFrame(std::shared_ptr<const std::string> message) override;
  void SendControl(std::shared_ptr<const std::string> message) override;
  void Finish() override;
  /// @brief Closes with 1001 "going away" (the server drains).
  void GoAway();

 private:
  void OnAccept(boost::beast::error_code ec);
  void DoRead();
  void OnRead(boost::beast::error_code ec, std::size_t bytes);
  void DoWrite();
  void OnWrite(boost::beast::error_code ec, std::size_t bytes);
  void DoClose(boost::beast::websocket::close_code code);
  void Command(const std::string& bytes);

  boost::beast::websocket::stream<boost::beast::tcp_stream> ws_;
  boost::beast::flat_buffer buffer_;
  Server& server_;
  std::shared_ptr<Session> session_;
  const StreamFormat format_;
  const bool lossless_;
  const bool authorized_;
  std::atomic<std::size_t> backlog_{0};  // frames given and not yet written

  // On the strand only.
  std::deque<std::shared_ptr<const std::string>> control_;
  std::deque<std::shared_ptr<const std::string>> frames_;  // unsent: at most one unless lossless
  std::shared_ptr<const std::string> in_flight_;  // the message being written
  bool in_flight_is_frame_ = false;
  bool accepted_ = false, closing_ = false, finish_ = false;
  std::optional<boost::beast::websocket::close_code> close_after_write_;
};

}  // namespace bleedsim::server
