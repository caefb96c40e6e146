// HTTP connection handling in Boost.Beast's shape: each async step a DoX()/OnX() pair.
#include "http_session.h"

#include <boost/asio/dispatch.hpp>

#include <chrono>
#include <iostream>

namespace bleedsim::server {
namespace beast = boost::beast;

namespace {
void Fail(beast::error_code ec, const char* what) {
  if (ec == beast::http::error::end_of_stream || ec == boost::asio::error::operation_aborted ||
      ec == beast::error::timeout) {
    return;  // a closed or idle peer is not an error
  }
  std::cerr << "bleedsim-server: " << what << ": " << ec.message() << "\n";
}
}  // namespace

void HttpSession::Run() {
  boost::asio::dispatch(stream_.get_executor(),
                        beast::bind_front_handler(&HttpSession::DoRead, shared_from_this()));
}

void HttpSession::DoRead() {
  parser_.emplace();
  parser_->body_limit(routes_->Options().body_limit);
  parser_->header_limit(static_cast<std::uint32_t>(routes_->Options().header_limit));
  stream_.expires_after(std::chrono::seconds(routes_->Options().idle_timeout_s));
  http::async_read(stream_, buffer_, *parser_,
                   beast::bind_front_handler(&HttpSession::OnRead, shared_from_this()));
}

void HttpSession::OnRead(beast::error_code ec, std::size_t) {
  if (ec == http::error::end_of_stream) return DoClose();
  http::response<http::string_body> res;
  if (ec == http::error::body_limit || ec == http::error::header_limit) {
    res = Problem(11, false, ec == http::error::body_limit ? http::status::payload_too_large
                                                          : http::status::request_header_fields_too_large,
                  ec == http::error::body_limit
                      ? "the body exceeds " + std::to_string(routes_->Options().body_limit) + " bytes"
                      : "the headers exceed " + std::to_string(routes_->Options().header_limit) + " bytes");
  } else if (ec) {
    return Fail(ec, "read");
  } else {
    try {
      res = routes_->Handle(parser_->get());
    } catch (const std::exception& e) {
      res = Problem(parser_->get().version(), false, http::status::internal_server_error, e.what());
    }
  }
  const bool keep_alive = res.keep_alive();
  auto sp = std::make_shared<http::response<http::string_body>>(std::move(res));
  http::async_write(stream_, *sp,
                    [self = shared_from_this(), sp, keep_alive](beast::error_code wec, std::size_t n) {
                      self->OnWrite(keep_alive, wec, n);
                    });
}

void HttpSession::OnWrite(bool keep_alive, beast::error_code ec, std::size_t) {
  if (ec) return Fail(ec, "write");
  if (!keep_alive) return DoClose();
  DoRead();
}

void HttpSession::DoClose() {
  beast::error_code ec;
  stream_.socket().shutdown(boost::asio::ip::tcp::socket::shutdown_send, ec);
}

}  // namespace bleedsim::server
