// What the server accepts from a client: problems in RFC 9457's shape, and scenes whose meshes
// stay inside the assets and uploads folders.
#include "session.h"

#include <bleedsim/errors.h>

#include <filesystem>
#include <map>

namespace bleedsim::server {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A mesh name must stay inside its folder: relative, no "..", and no link leading outside.
std::string ResolveMeshName(const std::string& name, const MeshFolders& folders) {
  const fs::path p(name);
  if (p.is_absolute() || name.empty()) throw SceneError("/skin/mesh", "a mesh is named relative to the assets folder");
  for (const auto& part : p) {
    if (part == "..") throw SceneError("/skin/mesh", "a mesh name may not contain '..'");
  }
  const bool upload = *p.begin() == "uploads";
  const std::string base = upload ? folders.uploads : folders.assets;
  if (base.empty()) {
    throw SceneError("/skin/mesh", "this server reads no mesh files (start it with --assets DIR, or upload one)");
  }
  const fs::path full = upload ? fs::path(base) / p.lexically_relative("uploads") : fs::path(base) / p;
  std::error_code ec;
  const fs::path real = fs::weakly_canonical(full, ec), root = fs::weakly_canonical(base, ec);
  const auto rel = real.lexically_relative(root);
  if (ec || rel.empty() || *rel.begin() == "..") {
    throw SceneError("/skin/mesh", "'" + name + "' leads outside the mesh folder");
  }
  if (!fs::is_regular_file(real, ec)) throw SceneError("/skin/mesh", "no mesh named '" + name + "'");
  return real.string();
}

}  // namespace

json ProblemJson(int status, const std::string& detail, const std::string& pointer) {
  static const std::map<int, const char*> titles = {
      {400, "Bad Request"},       {401, "Unauthorized"},          {403, "Forbidden"},
      {404, "Not Found"},         {405, "Method Not Allowed"},    {406, "Not Acceptable"},
      {408, "Request Timeout"},   {409, "Conflict"},              {413, "Content Too Large"},
      {415, "Unsupported Media Type"}, {422, "Unprocessable Content"}, {429, "Too Many Requests"},
      {431, "Request Header Fields Too Large"}, {500, "Internal Server Error"},
      {503, "Service Unavailable"}};
  const auto it = titles.find(status);
  json p = {{"type", "about:blank"}, {"title", it != titles.end() ? it->second : "Error"}, {"status", status},
            {"detail", detail}};
  if (!pointer.empty()) p["pointer"] = pointer;
  return p;
}

Reply ProblemReply(int status, const std::string& detail, const std::string& pointer) {
  return Reply{status, ProblemJson(status, detail, pointer), ""};
}

Scene LoadClientScene(const json& doc, const MeshFolders& folders) {
  if (!doc.is_object()) throw SceneError("", "a scene is a JSON object");
  json d = doc;
  std::string mesh_path;
  if (d.contains("skin") && d["skin"].is_object() && d["skin"].contains("mesh") && d["skin"]["mesh"].is_string() &&
      !d["skin"]["mesh"].get<std::string>().empty()) {
    mesh_path = ResolveMeshName(d["skin"]["mesh"].get<std::string>(), folders);
  }
  // LoadScene reads a relative mesh name from its base folder: give it the checked file's folder.
  const std::string base = mesh_path.empty() ? "." : fs::path(mesh_path).parent_path().string();
  if (!mesh_path.empty()) d["skin"]["mesh"] = fs::path(mesh_path).filename().string();
  Scene sc = LoadScene(d, base);
  if (!mesh_path.empty()) sc.resolved["skin"]["mesh"] = doc["skin"]["mesh"];
  return sc;
}

}  // namespace bleedsim::server
