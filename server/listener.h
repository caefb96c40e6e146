// Accepts TCP connections and hands each to an HttpSession; over the connection limit, answers 503.
#pragma once

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>

#include <memory>

namespace bleedsim::server {

struct Server;

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  /// @throw boost::system::system_error when the address cannot be bound.
  Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint, Server& server);
  void Run() { DoAccept(); }
  /// @brief Stops accepting (the server drains).
  void Stop();
  unsigned short Port() const { return port_; }

 private:
  void DoAccept();
  void OnAccept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket);

  boost::asio::io_context& ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  Server& server_;
  unsigned short port_ = 0;
};

}  // namespace bleedsim::server
