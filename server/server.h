// The server's shared parts: options, metrics, the session registry, the routes, and every open
// WebSocket stream (to close them when the server drains).
#pragma once

#include "metrics.h"
#include "routes.h"
#include "session.h"

#include <boost/asio/io_context.hpp>

#include <memory>
#include <mutex>
#include <vector>

namespace bleedsim::server {

class WebsocketSession;

struct Server {
  Server(boost::asio::io_context& io, ServerOptions o);
  boost::asio::io_context& ioc;
  ServerOptions options;
  Metrics metrics;
  Registry registry;
  Routes routes;

  std::mutex streams_mu;
  std::vector<std::weak_ptr<WebsocketSession>> streams;
  /// @brief Closes every stream with "going away" (the server drains).
  void CloseStreams();
};

/// @brief One JSON line on stderr for a request.
void LogRequest(const std::string& remote, const Request& req, const std::string& route, int status,
                std::size_t bytes, double seconds);

}  // namespace bleedsim::server
