// Beast's HTTP and WebSocket clients, run on a private io_context one operation at a time, each
// with a deadline, so that a dead or silent server costs at most the timeout.
#include "server_client.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <cstdio>
#include <regex>
#include <sstream>

namespace bleedsim::cli {
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

ServerProblem::ServerProblem(int status, nlohmann::json problem)
    : std::runtime_error(problem.is_object() && problem.contains("detail")
                             ? problem["detail"].get<std::string>()
                             : "the server answered " + std::to_string(status)),
      status_(status), problem_(std::move(problem)) {}

namespace {

// Runs the io_context until `done` or the deadline; a late operation is cancelled.
template <class Stream_>
void RunUntil(asio::io_context& ioc, bool& done, std::chrono::milliseconds limit, Stream_& stream,
              const std::string& what) {
  ioc.restart();
  ioc.run_for(limit);
  if (!done) {
    beast::get_lowest_layer(stream).cancel();
    ioc.restart();
    ioc.run_for(std::chrono::milliseconds(200));
    char text[32];
    std::snprintf(text, sizeof(text), "%.1f", static_cast<double>(limit.count()) / 1000.0);
    throw Unreachable(std::string("no answer within ") + text + " s (" + what + ")");
  }
}

void Connect(asio::io_context& ioc, beast::tcp_stream& stream, const std::string& host, const std::string& port,
             std::chrono::milliseconds limit) {
  tcp::resolver resolver(ioc);
  beast::error_code ec;
  const auto endpoints = resolver.resolve(host, port, ec);
  if (ec) throw Unreachable("cannot resolve " + host + ": " + ec.message());
  bool done = false;
  stream.expires_after(limit);
  stream.async_connect(endpoints, [&](beast::error_code e, const tcp::endpoint&) {
    ec = e;
    done = true;
  });
  RunUntil(ioc, done, limit + std::chrono::milliseconds(100), stream, "connect");
  if (ec) throw Unreachable("cannot reach http://" + host + ":" + port + "/: " + ec.message());
  stream.socket().set_option(tcp::no_delay(true));
}

}  // namespace

ServerClient::ServerClient(const std::string& url, std::string token, std::chrono::milliseconds timeout)
    : url_(url), token_(std::move(token)), timeout_(timeout) {
  static const std::regex pattern(R"(^http://([^/:]+)(?::(\d+))?/?$)");
  std::smatch m;
  if (!std::regex_match(url, m, pattern)) throw std::invalid_argument("--server takes http://HOST:PORT, not '" + url + "'");
  host_ = m[1];
  port_ = m[2].matched ? std::string(m[2]) : "80";
  if (url_.back() != '/') url_ += '/';
}

ServerClient::~ServerClient() = default;

HttpReply ServerClient::Request(const std::string& method, const std::string& target, const std::string& body,
                                const std::string& accept) {
  asio::io_context ioc;
  beast::tcp_stream stream(ioc);
  Connect(ioc, stream, host_, port_, timeout_);
  http::request<http::string_body> req{http::string_to_verb(method), target, 11};
  req.set(http::field::host, host_ + ":" + port_);
  req.set(http::field::user_agent, "bleedsim");
  req.set(http::field::accept, accept);
  if (!token_.empty()) req.set(http::field::authorization, "Bearer " + token_);
  if (!body.empty()) {
    req.set(http::field::content_type, "application/json");
    req.body() = body;
  }
  req.prepare_payload();
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(1u << 30);
  beast::error_code ec;
  bool done = false;
  stream.expires_after(timeout_);
  http::async_write(stream, req, [&](beast::error_code e, std::size_t) {
    if (e) {
      ec = e;
      done = true;
      return;
    }
    http::async_read(stream, buffer, parser, [&](beast::error_code e2, std::size_t) {
      ec = e2;
      done = true;
    });
  });
  RunUntil(ioc, done, timeout_ + std::chrono::milliseconds(100), stream, method + " " + target);
  if (ec == beast::error::timeout) {
    char text[32];
    std::snprintf(text, sizeof(text), "%.1f", static_cast<double>(timeout_.count()) / 1000.0);
    throw Unreachable(std::string("no answer within ") + text + " s (" + method + " " + target + ")");
  }
  if (ec) throw Unreachable(method + " " + target + ": " + ec.message());
  const auto& res = parser.get();
  return HttpReply{static_cast<int>(res.result_int()), std::string(res[http::field::content_type]), res.body()};
}

nlohmann::json ServerClient::Call(const std::string& method, const std::string& target, const nlohmann::json* body) {
  const HttpReply r = Request(method, target, body ? body->dump() : "");
  nlohmann::json doc;
  if (!r.body.empty()) {
    try {
      doc = nlohmann::json::parse(r.body);
    } catch (const nlohmann::json::exception&) {
      doc = {{"detail", r.body.substr(0, 200)}};
    }
  }
  if (r.status >= 400) throw ServerProblem(r.status, doc);
  return doc;
}

struct Stream::Impl {
  asio::io_context ioc;
  websocket::stream<beast::tcp_stream> ws{ioc};
  beast::flat_buffer buffer;
  bool reading = false, got = false;
  beast::error_code read_error;
};

Stream::Stream(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Stream::~Stream() = default;

std::unique_ptr<Stream> ServerClient::Open(const std::string& session, const std::string& query) {
  auto impl = std::make_unique<Stream::Impl>();
  Connect(impl->ioc, beast::get_lowest_layer(impl->ws), host_, port_, timeout_);
  beast::get_lowest_layer(impl->ws).expires_never();
  websocket::permessage_deflate pmd;
  pmd.client_enable = true;
  impl->ws.set_option(pmd);
  impl->ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::client));
  const std::string token = token_;
  impl->ws.set_option(websocket::stream_base::decorator([token](websocket::request_type& req) {
    req.set(http::field::user_agent, "bleedsim");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
  }));
  impl->ws.read_message_max(1u << 30);
  websocket::response_type res;
  beast::error_code ec;
  bool done = false;
  const std::string target = "/api/v1/sessions/" + session + "/stream" + (query.empty() ? "" : "?" + query);
  impl->ws.async_handshake(res, host_ + ":" + port_, target, [&](beast::error_code e) {
    ec = e;
    done = true;
  });
  RunUntil(impl->ioc, done, timeout_, impl->ws, "WebSocket handshake");
  if (ec == websocket::error::upgrade_declined) {
    nlohmann::json body;
    try {
      body = nlohmann::json::parse(res.body());
    } catch (const nlohmann::json::exception&) {
      body = {{"detail", "the server refused the stream (" + std::to_string(res.result_int()) + ")"}};
    }
    throw ServerProblem(static_cast<int>(res.result_int()), body);
  }
  if (ec) throw Unreachable("the stream of session " + session + ": " + ec.message());
  impl->ws.binary(true);
  return std::unique_ptr<Stream>(new Stream(std::move(impl)));
}

std::optional<std::string> Stream::Read(std::chrono::milliseconds wait) {
  Impl& s = *impl_;
  if (!s.reading) {
    s.reading = true;
    s.got = false;
    s.ws.async_read(s.buffer, [&s](beast::error_code e, std::size_t) {
      s.read_error = e;
      s.got = true;
    });
  }
  s.ioc.restart();
  const auto deadline = std::chrono::steady_clock::now() + wait;
  while (!s.got && std::chrono::steady_clock::now() < deadline) s.ioc.run_one_until(deadline);
  if (!s.got) return std::nullopt;  // the read stays pending for the next call
  s.reading = false;
  if (s.read_error) throw Unreachable("the stream closed: " + s.read_error.message());
  std::string message = beast::buffers_to_string(s.buffer.data());
  s.buffer.consume(s.buffer.size());
  return message;
}

void Stream::Close() { beast::get_lowest_layer(impl_->ws).close(); }

int Stream::CloseCode() const { return static_cast<int>(impl_->ws.reason().code); }

nlohmann::json ParseStroke(const std::string& text) {
  nlohmann::json points = nlohmann::json::array();
  std::stringstream list(text);
  for (std::string point; std::getline(list, point, ';');) {
    if (point.empty()) continue;
    std::stringstream coords(point);
    nlohmann::json p = nlohmann::json::array();
    for (std::string c; std::getline(coords, c, ',');) {
      try {
        std::size_t used = 0;
        const double v = std::stod(c, &used);
        if (used != c.size() && c.find_first_not_of(' ', used) != std::string::npos) throw std::invalid_argument(c);
        p.push_back(v);
      } catch (const std::exception&) {
        throw std::invalid_argument("--stroke: '" + c + "' is not a number (points are x,y,z;x,y,z;... in metres)");
      }
    }
    if (p.size() != 3) throw std::invalid_argument("--stroke: '" + point + "' is not a point x,y,z");
    points.push_back(p);
  }
  if (points.size() < 2) throw std::invalid_argument("--stroke needs two points or more: x,y,z;x,y,z");
  return points;
}

}  // namespace bleedsim::cli
