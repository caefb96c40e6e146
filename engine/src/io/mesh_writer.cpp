// Blood-surface exports: binary PLY with a hardening property, OBJ with vertex colours, binary
// glTF 2.0 with a _HARDENING attribute, and POV-Ray scenes with both palettes of DESIGN §1.
#include <bleedsim/errors.h>
#include <bleedsim/skin.h>
#include <bleedsim/surface.h>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

namespace bleedsim {
namespace {

constexpr int kPovLevels = 16;  // hardening levels of the POV-Ray texture list

std::ofstream Open(const std::string& path, bool binary) {
  std::ofstream out(path, binary ? std::ios::binary : std::ios::out);
  if (!out) throw Error("cannot write '" + path + "'");
  return out;
}

void Finish(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) throw Error("cannot write '" + path + "'");
}

void WritePly(const std::string& path, const SurfaceMesh& m) {
  std::ofstream out = Open(path, true);
  out << "ply\nformat binary_little_endian 1.0\ncomment bleedsim blood surface\n"
      << "element vertex " << m.vertices.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property float nx\nproperty float ny\nproperty float nz\n"
      << "property float hardening\n"
      << "element face " << m.triangles.size() << "\n"
      << "property list uchar uint vertex_indices\nend_header\n";
  std::vector<float> rows;
  rows.reserve(m.vertices.size() * 7);
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    rows.insert(rows.end(), {m.vertices[i].x(), m.vertices[i].y(), m.vertices[i].z(), m.normals[i].x(),
                             m.normals[i].y(), m.normals[i].z(), m.hardening[i]});
  }
  out.write(reinterpret_cast<const char*>(rows.data()), static_cast<std::streamsize>(rows.size() * sizeof(float)));
  std::vector<char> faces(m.triangles.size() * 13);
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    faces[t * 13] = 3;
    std::memcpy(&faces[t * 13 + 1], m.triangles[t].data(), 12);
  }
  out.write(faces.data(), static_cast<std::streamsize>(faces.size()));
  Finish(out, path);
}

void WriteObj(const std::string& path, const SurfaceMesh& m) {
  std::ofstream out = Open(path, false);
  out << "# bleedsim blood surface: vertex colours are the realistic palette of the hardening\n";
  char line[160];
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    const Eigen::Vector3f c = RealisticColour(m.hardening[i]);
    std::snprintf(line, sizeof(line), "v %.7g %.7g %.7g %.4f %.4f %.4f\n", double(m.vertices[i].x()),
                  double(m.vertices[i].y()), double(m.vertices[i].z()), double(c.x()), double(c.y()), double(c.z()));
    out << line;
  }
  for (const auto& n : m.normals) {
    std::snprintf(line, sizeof(line), "vn %.5f %.5f %.5f\n", double(n.x()), double(n.y()), double(n.z()));
    out << line;
  }
  for (const auto& t : m.triangles) {
    out << "f " << t[0] + 1 << "//" << t[0] + 1 << " " << t[1] + 1 << "//" << t[1] + 1 << " " << t[2] + 1
        << "//" << t[2] + 1 << "\n";
  }
  Finish(out, path);
}

}  // namespace

// glTF 2.0 binary (Khronos spec §4.4): a JSON chunk and a BIN chunk, each 4-byte aligned.
std::string EncodeGlb(const SurfaceMesh& m) {
  const std::size_t nv = m.vertices.size();
  std::vector<char> bin;
  auto append = [&bin](const void* data, std::size_t bytes) {
    const std::size_t at = bin.size();
    bin.resize(at + bytes);
    if (bytes) std::memcpy(bin.data() + at, data, bytes);
    return at;
  };
  std::vector<float> colours;
  colours.reserve(nv * 4);
  for (const float h : m.hardening) {
    const Eigen::Vector3f c = RealisticColour(h);
    // glTF colours are linear; the palette is sRGB.
    for (int k = 0; k < 3; ++k) colours.push_back(std::pow(c[k], 2.2f));
    colours.push_back(1.0f);
  }
  const std::size_t pos_at = append(m.vertices.data(), nv * 12);
  const std::size_t nrm_at = append(m.normals.data(), nv * 12);
  const std::size_t col_at = append(colours.data(), nv * 16);
  const std::size_t hard_at = append(m.hardening.data(), nv * 4);
  const std::size_t idx_at = append(m.triangles.data(), m.triangles.size() * 12);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& v : m.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  if (nv == 0) lo = hi = Eigen::Vector3f::Zero();
  using nlohmann::json;
  auto view = [](std::size_t offset, std::size_t length, int target) {
    return json{{"buffer", 0}, {"byteOffset", offset}, {"byteLength", length}, {"target", target}};
  };
  auto accessor = [](int v, int type, std::size_t count, const char* kind) {
    return json{{"bufferView", v}, {"componentType", type}, {"count", count}, {"type", kind}};
  };
  json gltf = {
      {"asset", {{"version", "2.0"}, {"generator", "bleedsim"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", "blood"}}}},
      {"materials",
       {{{"name", "blood"},
         {"pbrMetallicRoughness", {{"baseColorFactor", {1, 1, 1, 1}}, {"metallicFactor", 0.0}, {"roughnessFactor", 0.25}}}}}},
      {"meshes",
       {{{"name", "blood"},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"COLOR_0", 2}, {"_HARDENING", 3}}},
            {"indices", 4},
            {"material", 0},
            {"mode", 4}}}}}}},
      {"buffers", {{{"byteLength", bin.size()}}}},
      {"bufferViews",
       {view(pos_at, nv * 12, 34962), view(nrm_at, nv * 12, 34962), view(col_at, nv * 16, 34962),
        view(hard_at, nv * 4, 34962), view(idx_at, m.triangles.size() * 12, 34963)}},
      {"accessors",
       {accessor(0, 5126, nv, "VEC3"), accessor(1, 5126, nv, "VEC3"), accessor(2, 5126, nv, "VEC4"),
        accessor(3, 5126, nv, "SCALAR"), accessor(4, 5125, m.triangles.size() * 3, "SCALAR")}},
  };
  gltf["accessors"][0]["min"] = {lo.x(), lo.y(), lo.z()};
  gltf["accessors"][0]["max"] = {hi.x(), hi.y(), hi.z()};
  std::string text = gltf.dump();
  text.resize((text.size() + 3) / 4 * 4, ' ');
  bin.resize((bin.size() + 3) / 4 * 4, '\0');
  const auto u32 = [](std::size_t v) { return static_cast<std::uint32_t>(v); };
  const std::uint32_t header[3] = {0x46546C67u, 2u, u32(12 + 8 + text.size() + 8 + bin.size())};
  const std::uint32_t json_chunk[2] = {u32(text.size()), 0x4E4F534Au};
  const std::uint32_t bin_chunk[2] = {u32(bin.size()), 0x004E4942u};
  std::string glb;
  glb.reserve(header[2]);
  glb.append(reinterpret_cast<const char*>(header), 12);
  glb.append(reinterpret_cast<const char*>(json_chunk), 8);
  glb.append(text);
  glb.append(reinterpret_cast<const char*>(bin_chunk), 8);
  glb.append(bin.data(), bin.size());
  return glb;
}

namespace {

void WriteGlb(const std::string& path, const SurfaceMesh& m) {
  const std::string glb = EncodeGlb(m);
  std::ofstream out = Open(path, true);
  out.write(glb.data(), static_cast<std::streamsize>(glb.size()));
  Finish(out, path);
}

// POV-Ray is left-handed: z is mirrored so the scene is not.
void PovVector(std::ostream& out, float x, float y, float z) {
  char s[96];
  std::snprintf(s, sizeof(s), "<%.6g,%.6g,%.6g>", double(x), double(y), double(-z));
  out << s;
}

// Area-weighted vertex normals, for a smooth-shaded skin.
std::vector<Eigen::Vector3f> VertexNormals(const TriangleMesh& m) {
  std::vector<Eigen::Vector3f> n(m.vertices.size(), Eigen::Vector3f::Zero());
  for (const auto& t : m.triangles) {
    const Eigen::Vector3f f = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    for (int e = 0; e < 3; ++e) n[t[e]] += f;
  }
  for (auto& v : n) v = v.squaredNorm() > 0 ? Eigen::Vector3f(v.normalized()) : Eigen::Vector3f::UnitY();
  return n;
}

void WritePovMesh(std::ostream& out, const std::vector<Eigen::Vector3f>& v, const std::vector<Eigen::Vector3f>* n,
                  const std::vector<std::array<std::uint32_t, 3>>& faces, const std::vector<int>* level) {
  out << "mesh2 {\n  vertex_vectors { " << v.size();
  for (const auto& p : v) {
    out << ",\n    ";
    PovVector(out, p.x(), p.y(), p.z());
  }
  out << " }\n";
  if (n) {
    out << "  normal_vectors { " << n->size();
    for (const auto& p : *n) {
      out << ",\n    ";
      PovVector(out, p.x(), p.y(), p.z());
    }
    out << " }\n";
  }
  if (level) {
    out << "  texture_list { " << kPovLevels;
    for (int k = 0; k < kPovLevels; ++k) out << ",\n    BloodTexture(" << double(k) / (kPovLevels - 1) << ")";
    out << " }\n";
  }
  out << "  face_indices { " << faces.size();
  for (const auto& f : faces) {
    // Mirroring z reverses the winding: keep faces counter-clockwise from outside.
    out << ",\n    <" << f[0] << "," << f[2] << "," << f[1] << ">";
    if (level) out << "," << (*level)[f[0]] << "," << (*level)[f[2]] << "," << (*level)[f[1]];
  }
  out << " }\n}\n";
}

void WritePov(const std::string& path, const SurfaceMesh& m, const TriangleMesh* skin, const CameraFocus& focus) {
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  // The skin once per folder, included by every frame.
  const std::filesystem::path skin_inc = dir / "skin.inc";
  Eigen::Vector3d lo, hi;
  if (skin) {
    skin->Bounds(lo, hi);
    if (!std::filesystem::exists(skin_inc)) {
      std::ofstream out = Open(skin_inc.string(), false);
      out << "// bleedsim skin mesh\n#declare Skin = ";
      std::vector<std::array<std::uint32_t, 3>> faces;
      for (const auto& t : skin->triangles) {
        faces.push_back({static_cast<std::uint32_t>(t[0]), static_cast<std::uint32_t>(t[1]),
                         static_cast<std::uint32_t>(t[2])});
      }
      const std::vector<Eigen::Vector3f> normals = VertexNormals(*skin);
      WritePovMesh(out, skin->vertices, &normals, faces, nullptr);
      Finish(out, skin_inc.string());
    }
  } else {
    lo = hi = Eigen::Vector3d::Zero();
    for (const auto& v : m.vertices) {
      lo = lo.cwiseMin(v.cast<double>());
      hi = hi.cwiseMax(v.cast<double>());
    }
  }
  if ((focus.hi - focus.lo).norm() > 0) {
    lo = focus.lo;
    hi = focus.hi;
  }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double size = std::max((hi - lo).norm(), 1e-3);
  std::ofstream out = Open(path, false);
  out << "// bleedsim frame: the blood surface" << (skin ? " on the skin" : "") << ".\n"
      << "// Render: povray +I<this file> +O<frame>.png +W1280 +H720 +A0.1 Declare=Palette=0|1\n"
      << "// Palette 1: realistic (fresh red drying to dark brown-red); 0: the paper's hardening\n"
      << "// map (translucent red to opaque blue). Colours are linear (assumed_gamma 1).\n"
      << "#version 3.7;\n#ifndef (Palette) #declare Palette = 1; #end\n"
      << "global_settings { assumed_gamma 1.0 }\n"
      << "background { color rgb <0.93, 0.94, 0.96> }\n";
  out << "camera { perspective location ";
  PovVector(out, float(centre.x() + 0.3 * size), float(centre.y() + 1.0 * size), float(centre.z() + 1.0 * size));
  out << " look_at ";
  PovVector(out, float(centre.x()), float(centre.y()), float(centre.z()));
  out << " angle 42 }\n";
  out << "light_source { ";
  PovVector(out, float(centre.x() - 2 * size), float(centre.y() + 3 * size), float(centre.z() + 2 * size));
  out << " color rgb 1.0 area_light <" << size << ",0,0>, <0,0," << size << ">, 4, 4 adaptive 1 jitter }\n";
  out << "light_source { ";
  PovVector(out, float(centre.x() + 2 * size), float(centre.y() + size), float(centre.z() - size));
  out << " color rgb 0.35 shadowless }\n";
  out << "#macro BloodTexture(H)\n"
      << "  #if (Palette = 0)\n"
      << "    texture { pigment { color rgbt <0.85 * (1 - H), 0.05, 0.9 * H, 0.65 * (1 - H)> }\n"
      << "              finish { ambient 0.05 diffuse 0.7 specular 0.5 roughness 0.01 } }\n"
      << "  #else\n"
      << "    #local C = <0.32, 0.005, 0.009> * (1 - H) + <0.035, 0.008, 0.005> * H;\n"
      << "    texture { pigment { color rgb C }\n"
      << "              finish { ambient 0.02 diffuse 0.75 specular 0.9 * (1 - 0.7 * H) roughness 0.004 + 0.04 * H\n"
      << "                       reflection { 0.06 * (1 - H) } } }\n"
      << "  #end\n#end\n";
  if (skin) {
    out << "#include \"skin.inc\"\n"
        << "object { Skin texture { pigment { color rgb <0.66, 0.40, 0.29> }\n"
        << "  finish { ambient 0.04 diffuse 0.8 specular 0.08 roughness 0.05 } } }\n";
  }
  if (!m.triangles.empty()) {
    std::vector<int> level(m.hardening.size());
    for (std::size_t i = 0; i < level.size(); ++i) {
      level[i] = std::clamp(static_cast<int>(std::lround(m.hardening[i] * (kPovLevels - 1))), 0, kPovLevels - 1);
    }
    out << "#declare Blood = ";
    WritePovMesh(out, m.vertices, &m.normals, m.triangles, &level);
    out << "object { Blood }\n";
  }
  Finish(out, path);
}

}  // namespace

Eigen::Vector3f RealisticColour(float h) {
  const float t = std::clamp(h, 0.0f, 1.0f);
  return (1.0f - t) * Eigen::Vector3f(0.75f, 0.06f, 0.07f) + t * Eigen::Vector3f(0.30f, 0.09f, 0.07f);
}

MeshFormat ParseMeshFormat(const std::string& name) {
  if (name == "ply") return MeshFormat::kPly;
  if (name == "obj") return MeshFormat::kObj;
  if (name == "glb") return MeshFormat::kGlb;
  if (name == "pov") return MeshFormat::kPov;
  throw InputError("--format '" + name + "' is not one of: ply, obj, glb, pov");
}

const char* MeshFormatExtension(MeshFormat f) {
  switch (f) {
    case MeshFormat::kPly: return "ply";
    case MeshFormat::kObj: return "obj";
    case MeshFormat::kGlb: return "glb";
    case MeshFormat::kPov: return "pov";
  }
  return "";
}

void WriteSurface(const std::string& path, MeshFormat format, const SurfaceMesh& blood, const TriangleMesh* skin,
                  const CameraFocus& focus) {
  switch (format) {
    case MeshFormat::kPly: WritePly(path, blood); break;
    case MeshFormat::kObj: WriteObj(path, blood); break;
    case MeshFormat::kGlb: WriteGlb(path, blood); break;
    case MeshFormat::kPov: WritePov(path, blood, skin, focus); break;
  }
}

}  // namespace bleedsim
