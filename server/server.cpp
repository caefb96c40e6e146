// The server's shared parts and its request log.
#include "server.h"

#include "log.h"
#include "websocket_session.h"

#include <chrono>
#include <ctime>
#include <iostream>

namespace bleedsim::server {

namespace {
MeshFolders Folders(const ServerOptions& o) { return MeshFolders{o.assets, o.uploads_dir}; }
}  // namespace

Server::Server(boost::asio::io_context& io, ServerOptions o)
    : ioc(io), options(std::move(o)), registry(options.sessions, Folders(options), options.data_dir, metrics),
      routes(options, registry, metrics) {}

void Server::CloseStreams() {
  std::vector<std::shared_ptr<WebsocketSession>> live;
  {
    std::lock_guard lock(streams_mu);
    for (const auto& w : streams) {
      if (auto s = w.lock()) live.push_back(std::move(s));
    }
    streams.clear();
  }
  for (const auto& s : live) s->GoAway();
}

void LogRequest(const std::string& remote, const Request& req, const std::string& route, int status,
                std::size_t bytes, double seconds) {
  const std::string target(req.target());
  LogEvent({{"remote", remote},
            {"method", std::string(req.method_string())},
            {"path", target.substr(0, target.find('?'))},  // no query: it may hold a token
            {"route", route},
            {"status", status},
            {"bytes", bytes},
            {"ms", std::round(seconds * 1e5) / 100.0}});
}

}  // namespace bleedsim::server
