// One HTTP connection: reads a header, then a body under the route's limit, each within its
// timeout; answers one request at a time (the answer may come from a worker); hands a WebSocket
// upgrade to a WebsocketSession.
#pragma once

#include "routes.h"

#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <chrono>
#include <memory>
#include <optional>

namespace bleedsim::server {

class Server;

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(boost::asio::ip::tcp::socket&& socket, Server& server);
  ~HttpSession();
  void Run();

 private:
  void DoReadHeader(bool first);
  void OnReadHeader(boost::beast::error_code ec, std::size_t bytes);
  void OnReadBody(boost::beast::error_code ec, std::size_t bytes);
  void Answer();
  void Send(Response res);
  void OnWrite(bool keep_alive, boost::beast::error_code ec, std::size_t bytes);
  void Arm(int seconds, bool respond_408);
  void DoClose();

  boost::beast::tcp_stream stream_;
  boost::asio::steady_timer timer_;
  boost::beast::flat_buffer buffer_;
  Server& server_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::chrono::steady_clock::time_point started_;
  bool timed_out_ = false;
  bool respond_408_ = false;
  std::string remote_;
};

}  // namespace bleedsim::server
