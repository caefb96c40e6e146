// HTTP routes of bleedsim-server (DESIGN §3). Each handler validates its input and answers with
// JSON, protobuf, glTF or an RFC 9457 problem; work on a session's simulation goes to a worker.
#include "routes.h"

#include "wire.h"

#include <bleedsim/errors.h>
#include <bleedsim/params.h>
#include <bleedsim/scene.h>
#include <bleedsim/skin.h>
#include <bleedsim/wounds.h>

#include <boost/crc.hpp>

#include <filesystem>
#include <fstream>

namespace bleedsim::server {
namespace fs = std::filesystem;
using nlohmann::json;

extern const char* const kOpenApiYaml;  // docs/openapi.yaml, built in (openapi_text.cpp)
extern const char* const kWireProto;    // proto/bleedsim.proto, built in

namespace {

using V = http::verb;

Response Text(const Request& req, http::status status, std::string type, std::string body) {
  Response res{status, req.version()};
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

Response Json(const Request& req, const json& body, http::status status = http::status::ok) {
  return Text(req, status, "application/json", body.dump(2) + "\n");
}

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t at = 1;
  while (at <= path.size()) {
    const std::size_t next = path.find('/', at);
    parts.push_back(path.substr(at, next == std::string::npos ? std::string::npos : next - at));
    if (next == std::string::npos) break;
    at = next + 1;
  }
  return parts;
}

// Matches a path against a template; `args` receives the {name} segments.
bool Match(const std::string& tmpl, const std::string& path, std::vector<std::string>& args) {
  const auto t = Split(tmpl), p = Split(path);
  if (t.size() != p.size()) return false;
  args.clear();
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (!t[k].empty() && t[k].front() == '{') {
      if (p[k].empty()) return false;
      args.push_back(p[k]);
    } else if (t[k] != p[k]) {
      return false;
    }
  }
  return true;
}

std::string Query(const std::string& target, const std::string& key) {
  const auto q = target.find('?');
  if (q == std::string::npos) return "";
  std::size_t at = q + 1;
  while (at < target.size()) {
    const std::size_t amp = target.find('&', at);
    const std::string pair = target.substr(at, amp == std::string::npos ? std::string::npos : amp - at);
    const auto eq = pair.find('=');
    if (pair.substr(0, eq) == key) return eq == std::string::npos ? "" : pair.substr(eq + 1);
    if (amp == std::string::npos) break;
    at = amp + 1;
  }
  return "";
}

std::string PercentDecode(const std::string& s, bool& ok) {
  std::string out;
  ok = true;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%') {
      if (i + 2 >= s.size() || !std::isxdigit(static_cast<unsigned char>(s[i + 1])) ||
          !std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
        ok = false;
        return out;
      }
      out.push_back(static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16)));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

const char* MimeType(const std::string& ext) {
  static const std::map<std::string, const char*> types = {
      {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"}, {".map", "application/json"}, {".png", "image/png"},
      {".jpg", "image/jpeg"}, {".svg", "image/svg+xml"}, {".ico", "image/x-icon"},
      {".wasm", "application/wasm"}, {".md", "text/markdown; charset=utf-8"},
      {".txt", "text/plain; charset=utf-8"}, {".glb", "model/gltf-binary"}, {".woff2", "font/woff2"}};
  const auto it = types.find(ext);
  return it == types.end() ? "application/octet-stream" : it->second;
}

// Parses a JSON body; an empty body is `empty_value`.
bool ParseBody(const Request& req, json& out, Response& problem, json empty_value = json::object()) {
  if (req.body().empty()) {
    out = std::move(empty_value);
    return true;
  }
  try {
    out = json::parse(req.body());
    return true;
  } catch (const json::exception& e) {
    problem = ProblemResponse(req, 400, std::string("the body is not valid JSON: ") + e.what());
    return false;
  }
}

}  // namespace

Response ProblemResponse(const Request& req, int status, const std::string& detail, const std::string& pointer) {
  return Text(req, static_cast<http::status>(status), "application/problem+json",
              ProblemJson(status, detail, pointer).dump() + "\n");
}

Response Routes::ToResponse(const Request& req, const Reply& reply) {
  Response res = reply.status >= 400
                     ? Text(req, static_cast<http::status>(reply.status), "application/problem+json", reply.body.dump() + "\n")
                     : Json(req, reply.body, static_cast<http::status>(reply.status));
  if (!reply.location.empty()) res.set(http::field::location, reply.location);
  return res;
}

const std::vector<Route>& RouteTable() {
  static const std::vector<Route> table = {
      {V::get, "/healthz", false},
      {V::get, "/readyz", false},
      {V::get, "/metrics", false},
      {V::get, "/api/v1/openapi.yaml", false},
      {V::get, "/api/v1/wire.proto", false},
      {V::get, "/api/v1/schema", false},
      {V::get, "/api/v1/blades", false},
      {V::get, "/api/v1/scenes/default", false},
      {V::post, "/api/v1/scenes/check", false},
      {V::post, "/api/v1/meshes", true},
      {V::post, "/api/v1/sessions", true},
      {V::get, "/api/v1/sessions", false},
      {V::get, "/api/v1/sessions/{id}", false},
      {V::patch, "/api/v1/sessions/{id}", true},
      {V::delete_, "/api/v1/sessions/{id}", true},
      {V::post, "/api/v1/sessions/{id}/wounds", true},
      {V::post, "/api/v1/sessions/{id}/run", true},
      {V::post, "/api/v1/sessions/{id}/pause", true},
      {V::get, "/api/v1/sessions/{id}/skin", false},
      {V::get, "/api/v1/sessions/{id}/mesh", false},
      {V::get, "/api/v1/sessions/{id}/stream", false},
  };
  return table;
}

bool Routes::Authorized(const Request& req) const {
  if (options_.token.empty()) return true;
  const auto it = req.find(http::field::authorization);
  if (it != req.end() && it->value() == "Bearer " + options_.token) return true;
  // A browser's WebSocket cannot set headers: the stream also takes ?access_token=.
  const std::string target(req.target());
  return target.find("/stream") != std::string::npos && Query(target, "access_token") == options_.token;
}

void Routes::Handle(const Request& req, std::string& route_name, Respond respond) const {
  const std::string target(req.target());
  const std::string path = target.substr(0, target.find('?'));
  const V method = req.method() == V::head ? V::get : req.method();
  std::vector<std::string> args;
  std::string allowed;
  for (const auto& route : RouteTable()) {
    if (!Match(route.path, path, args)) continue;
    route_name = route.path;
    if (route.method != method) {
      allowed += (allowed.empty() ? "" : ", ") + std::string(http::to_string(route.method));
      continue;
    }
    if (route.mutating && !Authorized(req)) {
      auto res = ProblemResponse(req, 401, "this server needs a token: send 'Authorization: Bearer <token>'");
      res.set(http::field::www_authenticate, "Bearer");
      return respond(std::move(res));
    }
    try {
      return Dispatch(route, args, req, respond);
    } catch (const std::exception& e) {
      return respond(ProblemResponse(req, 500, e.what()));
    }
  }
  if (!allowed.empty()) {
    auto res = ProblemResponse(req, 405, path + " answers " + allowed);
    res.set(http::field::allow, allowed);
    return respond(std::move(res));
  }
  if (method == V::get && path.rfind("/api/", 0) != 0) {
    route_name = "/{static}";
    return respond(StaticFile(req, path));
  }
  route_name = "";
  respond(ProblemResponse(req, 404, "no route " + std::string(req.method_string()) + " " + path));
}

void Routes::Dispatch(const Route& route, const std::vector<std::string>& args, const Request& req,
                      Respond respond) const {
  const std::string& p = route.path;
  auto reply = [req, respond](Reply r) { respond(ToResponse(req, r)); };
  if (p == "/healthz") return respond(Json(req, {{"status", "ok"}}));
  if (p == "/readyz") {
    return respond(Json(req, {{"status", "ready"}, {"sessions", registry_.Count()},
                              {"max_sessions", registry_.Limits().max_sessions}}));
  }
  if (p == "/metrics") return respond(Text(req, http::status::ok, "text/plain; version=0.0.4", metrics_.Text()));
  if (p == "/api/v1/openapi.yaml") return respond(Text(req, http::status::ok, "application/yaml", kOpenApiYaml));
  if (p == "/api/v1/wire.proto") return respond(Text(req, http::status::ok, "text/plain; charset=utf-8", kWireProto));
  if (p == "/api/v1/schema") return respond(Json(req, ParamTableJson()));
  if (p == "/api/v1/blades") return respond(Json(req, BladesJson()));
  if (p == "/api/v1/scenes/default") return respond(Json(req, LoadScene(DefaultSceneJson()).resolved));
  if (p == "/api/v1/scenes/check") return respond(CheckScene(req));
  if (p == "/api/v1/meshes") return respond(UploadMesh(req));
  if (p == "/api/v1/sessions" && route.method == V::post) {
    json scene;
    Response problem;
    if (!ParseBody(req, scene, problem, json(nullptr))) return respond(std::move(problem));
    return registry_.Create(scene, reply);
  }
  if (p == "/api/v1/sessions") {
    json list = json::array();
    for (const auto& s : registry_.List()) list.push_back(s->Summary());
    return respond(Json(req, {{"sessions", list}}));
  }
  // Everything below is about one session.
  const auto session = registry_.Find(args.at(0));
  if (!session) return respond(ProblemResponse(req, 404, "no session '" + args.at(0) + "'"));
  if (p == "/api/v1/sessions/{id}" && route.method == V::get) return respond(Json(req, session->State()));
  if (p == "/api/v1/sessions/{id}" && route.method == V::delete_) {
    registry_.Delete(session->Id());
    Response res{http::status::no_content, req.version()};
    res.keep_alive(req.keep_alive());
    res.prepare_payload();
    return respond(std::move(res));
  }
  json body;
  Response problem;
  if (p == "/api/v1/sessions/{id}" && route.method == V::patch) {
    if (!ParseBody(req, body, problem)) return respond(std::move(problem));
    return registry_.Patch(session, body, reply);
  }
  if (p == "/api/v1/sessions/{id}/wounds") {
    if (!ParseBody(req, body, problem)) return respond(std::move(problem));
    return registry_.AddWound(session, body, reply);
  }
  if (p == "/api/v1/sessions/{id}/run") {
    if (!ParseBody(req, body, problem)) return respond(std::move(problem));
    return registry_.Run(session, body, reply);
  }
  if (p == "/api/v1/sessions/{id}/pause") return registry_.Pause(session, reply);
  if (p == "/api/v1/sessions/{id}/skin") return SendMesh(req, session->SkinMesh(), respond);
  if (p == "/api/v1/sessions/{id}/mesh") {
    return registry_.Mesh(session, [this, req, respond](std::shared_ptr<const SurfaceMesh> m) {
      SendMesh(req, *m, respond);
    });
  }
  if (p == "/api/v1/sessions/{id}/stream") {
    return respond(ProblemResponse(req, 426, "the stream is a WebSocket: send an Upgrade request"));
  }
  respond(ProblemResponse(req, 404, "no route " + p));
}

void Routes::SendMesh(const Request& req, const SurfaceMesh& mesh, const Respond& respond) const {
  const auto it = req.find(http::field::accept);
  const std::string accept = it == req.end() ? "" : std::string(it->value());
  const std::string target(req.target());
  if (accept.find("application/x-protobuf") != std::string::npos ||
      accept.find("application/protobuf") != std::string::npos) {
    MeshEncoding enc = MeshEncoding::kRaw;
    const std::string e = Query(target, "encoding");
    if (!e.empty() && !ParseMeshEncoding(e, enc)) {
      return respond(ProblemResponse(req, 400, "encoding is raw or meshopt, not '" + e + "'"));
    }
    return respond(Text(req, http::status::ok, "application/x-protobuf", EncodeMeshMessage(mesh, enc)));
  }
  if (accept.find("model/gltf-binary") != std::string::npos) {
    return respond(Text(req, http::status::ok, "model/gltf-binary", EncodeGlb(mesh)));
  }
  if (accept.empty() || accept.find("json") != std::string::npos || accept.find("*/*") != std::string::npos) {
    return respond(Json(req, MeshJson(mesh)));
  }
  respond(ProblemResponse(req, 406, "a mesh is served as application/json, application/x-protobuf or model/gltf-binary"));
}

std::shared_ptr<Session> Routes::StreamTarget(const Request& req, std::optional<Response>& error,
                                              StreamFormat& format, bool& lossless) const {
  const std::string target(req.target());
  const std::string path = target.substr(0, target.find('?'));
  std::vector<std::string> args;
  if (!Match("/api/v1/sessions/{id}/stream", path, args)) {
    error = ProblemResponse(req, 404, "no WebSocket at " + path);
    return nullptr;
  }
  format = StreamFormat{};
  const std::string e = Query(target, "encoding");
  if (!e.empty() && !ParseMeshEncoding(e, format.encoding)) {
    error = ProblemResponse(req, 400, "encoding is raw or meshopt, not '" + e + "'");
    return nullptr;
  }
  auto flag = [&](const char* key, bool& out) {
    const std::string v = Query(target, key);
    if (v.empty() || v == "0" || v == "false") return true;
    if (v == "1" || v == "true") return out = true;
    error = ProblemResponse(req, 400, std::string(key) + " is 1 or 0, not '" + v + "'");
    return false;
  };
  lossless = false;
  if (!flag("particles", format.particles) || !flag("lossless", lossless)) return nullptr;
  auto s = registry_.Find(args[0]);
  if (!s) error = ProblemResponse(req, 404, "no session '" + args[0] + "'");
  return s;
}

Response Routes::StaticFile(const Request& req, const std::string& path) const {
  bool ok = true;
  std::string rel = PercentDecode(path, ok);
  if (!ok || rel.find('\0') != std::string::npos) return ProblemResponse(req, 400, "a malformed path");
  if (rel == "/" || rel.empty()) rel = "/index.html";
  const fs::path p = fs::path(rel).relative_path();
  for (const auto& part : p) {
    if (part == ".." || part.string().front() == '.') return ProblemResponse(req, 404, "no file " + path);
  }
  if (options_.viewer_dir.empty()) return ProblemResponse(req, 404, "this server serves no viewer");
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(options_.viewer_dir, ec);
  const fs::path full = fs::weakly_canonical(root / p, ec);
  const auto inside = full.lexically_relative(root);
  if (ec || inside.empty() || *inside.begin() == ".." || !fs::is_regular_file(full, ec)) {
    return ProblemResponse(req, 404, "no file " + path);
  }
  std::ifstream in(full, std::ios::binary);
  std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto res = Text(req, http::status::ok, MimeType(full.extension().string()), std::move(body));
  res.set(http::field::cache_control, "no-cache");
  res.set("X-Content-Type-Options", "nosniff");
  return res;
}

Response Routes::CheckScene(const Request& req) const {
  json doc;
  Response problem;
  if (!ParseBody(req, doc, problem, DefaultSceneJson())) return problem;
  try {
    const Scene scene = LoadClientScene(doc, registry_.Folders());
    json wounds = json::array();
    for (const auto& w : ProjectWounds(scene)) wounds.push_back(w.ToJson());
    return Json(req, {{"ok", true}, {"wounds", wounds}});
  } catch (const SceneError& e) {
    return ProblemResponse(req, 422, e.what(), e.Pointer().empty() ? "/" : e.Pointer());
  } catch (const InputError& e) {
    return ProblemResponse(req, 422, e.what(), "/skin/mesh");
  }
}

Response Routes::UploadMesh(const Request& req) const {
  static const std::vector<std::string> kTypes = {".obj", ".ply", ".stl", ".glb", ".fbx", ".dae", ".off"};
  const std::string target(req.target());
  bool ok = true;
  const std::string name = PercentDecode(Query(target, "name"), ok);
  const std::string ext = fs::path(name).extension().string();
  if (!ok || name.empty() || std::find(kTypes.begin(), kTypes.end(), ext) == kTypes.end()) {
    return ProblemResponse(req, 422, "name the mesh with ?name=FILE and one of .obj .ply .stl .glb .fbx .dae .off",
                           "/name");
  }
  if (req.body().empty()) return ProblemResponse(req, 422, "the body is the mesh file, and it is empty");
  const std::string& uploads = registry_.Folders().uploads;
  boost::crc_32_type crc;
  crc.process_bytes(req.body().data(), req.body().size());
  char id[16];
  std::snprintf(id, sizeof(id), "%08x", crc.checksum());
  const std::string file = std::string(id) + ext;
  const fs::path tmp = fs::path(uploads) / ("part-" + file);  // keeps the extension assimp reads
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(req.body().data(), static_cast<std::streamsize>(req.body().size()));
    if (!out) return ProblemResponse(req, 500, "the upload could not be stored");
  }
  try {
    SkinParams params;
    params.enabled = true;
    params.mesh = tmp.string();
    const TriangleMesh mesh = MakeSkinMesh(params, ".");
    fs::rename(tmp, fs::path(uploads) / file);
    Eigen::Vector3d lo, hi;
    mesh.Bounds(lo, hi);
    return Json(req,
                {{"name", "uploads/" + file}, {"vertices", mesh.vertices.size()}, {"triangles", mesh.triangles.size()},
                 {"bounds", {{"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}}}},
                http::status::created);
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    return ProblemResponse(req, 422, std::string("the mesh cannot be used: ") + e.what());
  }
}

}  // namespace bleedsim::server
