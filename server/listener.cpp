// TCP accept loop of bleedsim-server.
#include "listener.h"

#include "http_session.h"

#include <iostream>

namespace bleedsim::server {

Listener::Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint,
                   std::shared_ptr<const Routes> routes)
    : ioc_(ioc), acceptor_(boost::asio::make_strand(ioc)), routes_(std::move(routes)) {
  acceptor_.open(endpoint.protocol());
  acceptor_.set_option(boost::asio::socket_base::reuse_address(true));
  acceptor_.bind(endpoint);
  acceptor_.listen(boost::asio::socket_base::max_listen_connections);
}

void Listener::DoAccept() {
  acceptor_.async_accept(boost::asio::make_strand(ioc_),
                         boost::beast::bind_front_handler(&Listener::OnAccept, shared_from_this()));
}

void Listener::OnAccept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket) {
  if (ec) {
    std::cerr << "bleedsim-server: accept: " << ec.message() << "\n";
  } else {
    std::make_shared<HttpSession>(std::move(socket), routes_)->Run();
  }
  DoAccept();
}

}  // namespace bleedsim::server
