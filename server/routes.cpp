// HTTP routes of bleedsim-server: health, the parameter schema and the default scene.
#include "routes.h"

#include <bleedsim/params.h>
#include <bleedsim/scene.h>

#include <nlohmann/json.hpp>

namespace bleedsim::server {
namespace {

http::response<http::string_body> Json(const http::request<http::string_body>& req,
                                       const nlohmann::json& body) {
  http::response<http::string_body> res{http::status::ok, req.version()};
  res.set(http::field::content_type, "application/json");
  res.keep_alive(req.keep_alive());
  res.body() = body.dump(2) + "\n";
  res.prepare_payload();
  return res;
}

}  // namespace

http::response<http::string_body> Problem(unsigned version, bool keep_alive, http::status status,
                                          const std::string& detail) {
  http::response<http::string_body> res{status, version};
  res.set(http::field::content_type, "application/problem+json");
  res.keep_alive(keep_alive);
  res.body() = nlohmann::json{{"type", "about:blank"},
                              {"title", std::string(http::obsolete_reason(status))},
                              {"status", static_cast<int>(status)},
                              {"detail", detail}}
                   .dump() +
               "\n";
  res.prepare_payload();
  return res;
}

http::response<http::string_body> Routes::Handle(const http::request<http::string_body>& req) const {
  const std::string target(req.target());
  const std::string path = target.substr(0, target.find('?'));
  if (path == "/healthz" || path == "/readyz") {
    if (req.method() != http::verb::get && req.method() != http::verb::head) {
      return Problem(req.version(), req.keep_alive(), http::status::method_not_allowed,
                     path + " answers GET only");
    }
    return Json(req, {{"status", "ok"}});
  }
  if (path == "/api/v1/schema" && req.method() == http::verb::get) return Json(req, ParamTableJson());
  if (path == "/api/v1/scenes/default" && req.method() == http::verb::get) {
    return Json(req, LoadScene(DefaultSceneJson()).resolved);
  }
  return Problem(req.version(), req.keep_alive(), http::status::not_found,
                 "no route " + std::string(req.method_string()) + " " + path);
}

}  // namespace bleedsim::server
