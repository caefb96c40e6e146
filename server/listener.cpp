// TCP accept loop of bleedsim-server.
#include "listener.h"

#include "http_session.h"
#include "server.h"

#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>

#include <iostream>

namespace bleedsim::server {

Listener::Listener(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& endpoint, Server& server)
    : ioc_(ioc), acceptor_(boost::asio::make_strand(ioc)), server_(server) {
  acceptor_.open(endpoint.protocol());
  acceptor_.set_option(boost::asio::socket_base::reuse_address(true));
  acceptor_.bind(endpoint);
  acceptor_.listen(boost::asio::socket_base::max_listen_connections);
  port_ = acceptor_.local_endpoint().port();
}

void Listener::Stop() {
  boost::asio::post(acceptor_.get_executor(), [self = shared_from_this()] {
    boost::beast::error_code ec;
    self->acceptor_.close(ec);
  });
}

void Listener::DoAccept() {
  acceptor_.async_accept(boost::asio::make_strand(ioc_),
                         boost::beast::bind_front_handler(&Listener::OnAccept, shared_from_this()));
}

void Listener::OnAccept(boost::beast::error_code ec, boost::asio::ip::tcp::socket socket) {
  if (ec == boost::asio::error::operation_aborted || !acceptor_.is_open()) return;  // stopped
  if (ec) {
    std::cerr << "bleedsim-server: accept: " << ec.message() << "\n";
  } else if (server_.metrics.connections >= server_.options.max_connections) {
    // A short answer fits the new socket's send buffer: written at once, then closed.
    static const std::string busy =
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/problem+json\r\nConnection: close\r\n"
        "Retry-After: 1\r\nContent-Length: 133\r\n\r\n"
        "{\"type\":\"about:blank\",\"title\":\"Service Unavailable\",\"status\":503,"
        "\"detail\":\"this server has too many connections (--max-connections)\"}";
    boost::beast::error_code wec;
    boost::asio::write(socket, boost::asio::buffer(busy), wec);
    socket.close(wec);
  } else {
    // Frames are large writes followed by small ones: without this, Nagle's algorithm and delayed
    // acknowledgements hold a frame's tail back by 40 ms.
    boost::beast::error_code nec;
    socket.set_option(boost::asio::ip::tcp::no_delay(true), nec);
    std::make_shared<HttpSession>(std::move(socket), server_)->Run();
  }
  DoAccept();
}

}  // namespace bleedsim::server
