// Accepts TCP connections and hands each to an HttpSession.
#pragma once

#include "routes.h"

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>

#include <memory>

namespace bleedsim::server {

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  /// @throw boost::system::system_error when the address cannot be bound.
  Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint,
           std::shared_ptr<const Routes> routes);
  void Run() { DoAccept(); }
  unsigned short Port() const { return acceptor_.local_endpoint().port(); }

 private:
  void DoAccept();
  void OnAccept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket);

  boost::asio::io_context& ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  std::shared_ptr<const Routes> routes_;
};

}  // namespace bleedsim::server
