// The HTTP routes of DESIGN §3: maps a request to a response, possibly later (work that needs a
// session's simulation runs on a worker and answers from there). Knows no sockets.
#pragma once

#include "metrics.h"
#include "session.h"

#include <boost/beast/http.hpp>

#include <functional>
#include <map>
#include <string>
#include <vector>

namespace bleedsim::server {

namespace http = boost::beast::http;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;
using Respond = std::function<void(Response)>;

struct ServerOptions {
  std::string host = "127.0.0.1";
  unsigned short port = 8080;
  std::string data_dir;
  std::string assets;
  std::string uploads_dir;                      ///< uploaded meshes (data-dir/uploads or a temporary folder)
  std::string viewer_dir;                       ///< static files served at /
  std::string token;
  std::string cors_origin;                      ///< "" : no CORS headers (the default)
  std::size_t body_limit = 1 << 20;             ///< bytes of a JSON request body
  std::size_t mesh_limit = 64 << 20;            ///< bytes of an uploaded mesh
  std::size_t header_limit = 8 << 10;           ///< bytes of a request's header
  std::size_t message_limit = 1 << 20;          ///< bytes of a WebSocket message from a client
  std::size_t max_connections = 256;
  int header_timeout_s = 10;                    ///< to receive a request's header
  int body_timeout_s = 10;                      ///< to receive its body
  int idle_timeout_s = 60;                      ///< an idle keep-alive connection is closed
  int workers = 0;                              ///< sessions stepped at once (0: half the cores)
  int io_threads = 1;
  SessionLimits sessions;
};

/// @brief One route: a method and a path template whose `{name}` segments match any segment.
struct Route {
  http::verb method;
  std::string path;  ///< "/api/v1/sessions/{id}"
  bool mutating;     ///< needs the token when one is set
};

/// @brief The routes, as served (for docs/openapi.yaml and its test).
const std::vector<Route>& RouteTable();

class Routes {
 public:
  Routes(const ServerOptions& options, Registry& registry, Metrics& metrics)
      : options_(options), registry_(registry), metrics_(metrics) {}

  /// @brief Answers a request through `respond`, at once or from a worker.
  /// @param route receives the matched route's template ("" when none) for logs and metrics.
  void Handle(const Request& req, std::string& route, Respond respond) const;
  /// @brief The session a WebSocket upgrade to /api/v1/sessions/{id}/stream is for; nullptr when
  /// the target is not a stream. Sets `error` to a response when the upgrade must be refused.
  std::shared_ptr<Session> StreamTarget(const Request& req, std::optional<Response>& error, StreamFormat& format,
                                        bool& lossless) const;
  /// @brief Whether the request carries the token (always true without one).
  bool Authorized(const Request& req) const;
  const ServerOptions& Options() const { return options_; }
  Registry& Sessions() const { return registry_; }

  /// @brief The response for a Reply from the registry.
  static Response ToResponse(const Request& req, const Reply& reply);

 private:
  void Dispatch(const Route& route, const std::vector<std::string>& args, const Request& req, Respond respond) const;
  Response StaticFile(const Request& req, const std::string& path) const;
  Response UploadMesh(const Request& req) const;
  Response CheckScene(const Request& req) const;
  void SendMesh(const Request& req, const SurfaceMesh& mesh, const Respond& respond) const;

  const ServerOptions& options_;
  Registry& registry_;
  Metrics& metrics_;
};

/// @brief A problem+json response.
Response ProblemResponse(const Request& req, int status, const std::string& detail, const std::string& pointer = "");

}  // namespace bleedsim::server
