// Skin meshes: the built-in procedural shapes and any file assimp reads, transformed to metres.
#include <bleedsim/errors.h>
#include <bleedsim/skin.h>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>

namespace bleedsim {
namespace {

using Eigen::Vector3f;
using Eigen::Vector3i;

TriangleMesh Plane(double sx, double sz) {
  TriangleMesh m;
  const auto hx = static_cast<float>(sx / 2), hz = static_cast<float>(sz / 2);
  m.vertices = {{-hx, 0, -hz}, {hx, 0, -hz}, {hx, 0, hz}, {-hx, 0, hz}};
  m.triangles = {{0, 3, 2}, {0, 2, 1}};  // normal +y
  return m;
}

TriangleMesh Box(double sx, double sy, double sz) {
  TriangleMesh m;
  const auto x = static_cast<float>(sx / 2), y = static_cast<float>(sy / 2),
             z = static_cast<float>(sz / 2);
  m.vertices = {{-x, -y, -z}, {x, -y, -z}, {x, y, -z}, {-x, y, -z},
                {-x, -y, z},  {x, -y, z},  {x, y, z},  {-x, y, z}};
  m.triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                 {3, 6, 2}, {3, 7, 6}, {0, 4, 7}, {0, 7, 3}, {1, 2, 6}, {1, 6, 5}};
  return m;
}

TriangleMesh Sphere(double r, int subdivisions) {
  // Icosphere: an icosahedron split `subdivisions` times, projected on the sphere.
  TriangleMesh m;
  const float t = static_cast<float>((1.0 + std::sqrt(5.0)) / 2.0);
  m.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                 {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                 {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                 {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& v : m.vertices) v.normalize();
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
      const int idx = static_cast<int>(m.vertices.size()) - 1;
      mid.emplace(key, idx);
      return idx;
    };
    std::vector<Vector3i> next;
    next.reserve(m.triangles.size() * 4);
    for (const auto& tri : m.triangles) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                c = midpoint(tri[2], tri[0]);
      next.push_back({tri[0], a, c});
      next.push_back({tri[1], b, a});
      next.push_back({tri[2], c, b});
      next.push_back({a, b, c});
    }
    m.triangles = std::move(next);
  }
  for (auto& v : m.vertices) v *= static_cast<float>(r);
  return m;
}

// A tapered elliptic cylinder along x from the wrist (x = −L/2) to the elbow (x = +L/2), closed by
// half-ellipsoid domes (a flat cut would leave a sharp rim, which no arm has). L is the whole
// length, domes included; each dome is as deep as its end is high.
TriangleMesh Forearm(double length, double wrist_z, double wrist_y, double elbow_z,
                     double elbow_y) {
  TriangleMesh m;
  constexpr int kAround = 96;
  constexpr int kDome = 12;
  const double x0 = -length / 2 + wrist_y, x1 = length / 2 - elbow_y;
  // Rings: wrist dome (tip excluded), the cylinder, the elbow dome (tip excluded).
  struct Ring {
    double x, az, ay;
  };
  std::vector<Ring> rings;
  auto semi = [&](double x) {
    const double s = std::clamp((x - x0) / (x1 - x0), 0.0, 1.0);
    return std::pair{wrist_z + s * (elbow_z - wrist_z), wrist_y + s * (elbow_y - wrist_y)};
  };
  for (int k = kDome - 1; k >= 1; --k) {
    const double th = 0.5 * std::numbers::pi * k / kDome;
    const auto [az, ay] = semi(x0);
    rings.push_back({x0 - wrist_y * std::sin(th), az * std::cos(th), ay * std::cos(th)});
  }
  const int along = std::max(8, static_cast<int>(std::ceil((x1 - x0) / 0.0025)));
  for (int i = 0; i <= along; ++i) {
    const double x = x0 + (x1 - x0) * i / along;
    const auto [az, ay] = semi(x);
    rings.push_back({x, az, ay});
  }
  for (int k = 1; k < kDome; ++k) {
    const double th = 0.5 * std::numbers::pi * k / kDome;
    const auto [az, ay] = semi(x1);
    rings.push_back({x1 + elbow_y * std::sin(th), az * std::cos(th), ay * std::cos(th)});
  }
  for (const Ring& r : rings) {
    for (int k = 0; k < kAround; ++k) {
      const double phi = 2.0 * std::numbers::pi * k / kAround;
      m.vertices.emplace_back(static_cast<float>(r.x), static_cast<float>(r.ay * std::sin(phi)),
                              static_cast<float>(r.az * std::cos(phi)));
    }
  }
  const int nrings = static_cast<int>(rings.size());
  for (int i = 0; i + 1 < nrings; ++i) {
    for (int k = 0; k < kAround; ++k) {
      const int a = i * kAround + k, b = i * kAround + (k + 1) % kAround;
      const int c = a + kAround, d = b + kAround;
      m.triangles.push_back({a, c, d});
      m.triangles.push_back({a, d, b});
    }
  }
  const int wrist = static_cast<int>(m.vertices.size());
  m.vertices.emplace_back(static_cast<float>(-length / 2), 0.f, 0.f);
  const int elbow = wrist + 1;
  m.vertices.emplace_back(static_cast<float>(length / 2), 0.f, 0.f);
  const int last = (nrings - 1) * kAround;
  for (int k = 0; k < kAround; ++k) {
    const int a = k, b = (k + 1) % kAround;
    m.triangles.push_back({wrist, a, b});  // counter-clockwise from outside, as the rings'
    m.triangles.push_back({elbow, last + b, last + a});
  }
  return m;
}

TriangleMesh ReadMeshFile(const std::string& path) {
  if (!std::filesystem::is_regular_file(path)) {
    throw MeshError("skin mesh '" + path + "' cannot be read: no such file");
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(
      path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                aiProcess_PreTransformVertices | aiProcess_FindDegenerates |
                aiProcess_SortByPType);
  if (scene == nullptr) {
    throw MeshError("skin mesh '" + path + "' cannot be read: " + importer.GetErrorString());
  }
  TriangleMesh m;
  for (unsigned k = 0; k < scene->mNumMeshes; ++k) {
    const aiMesh* mesh = scene->mMeshes[k];
    const int base = static_cast<int>(m.vertices.size());
    for (unsigned i = 0; i < mesh->mNumVertices; ++i) {
      const aiVector3D& v = mesh->mVertices[i];
      m.vertices.emplace_back(v.x, v.y, v.z);
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no surface
      m.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                             base + static_cast<int>(face.mIndices[1]),
                             base + static_cast<int>(face.mIndices[2])});
    }
  }
  if (m.triangles.empty()) {
    throw MeshError("skin mesh '" + path + "' is empty: it holds no triangles");
  }
  return m;
}

void Apply(const SkinTransform& tf, TriangleMesh& m) {
  const Eigen::Vector3d r = tf.rotate_deg * (std::numbers::pi / 180.0);
  const Eigen::Matrix3d rot = (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
                                  .toRotationMatrix();
  for (auto& v : m.vertices) {
    v = (rot * (tf.scale * v.cast<double>()) + tf.translate).cast<float>();
  }
}

double SizeAt(const std::vector<double>& size, std::size_t i, double fallback) {
  return i < size.size() ? size[i] : fallback;
}

}  // namespace

TriangleMesh MakeSkinMesh(const SkinParams& p, const std::string& base_dir) {
  TriangleMesh m;
  if (!p.mesh.empty()) {
    const std::filesystem::path path(p.mesh);
    m = ReadMeshFile(path.is_absolute() ? path.string() : (base_dir / path).string());
  } else if (p.shape == "plane") {
    m = Plane(SizeAt(p.size, 0, 0.2), SizeAt(p.size, 1, 0.2));
  } else if (p.shape == "box") {
    m = Box(SizeAt(p.size, 0, 0.1), SizeAt(p.size, 1, 0.1), SizeAt(p.size, 2, 0.1));
  } else if (p.shape == "sphere") {
    m = Sphere(SizeAt(p.size, 0, 0.05), 5);
  } else if (p.shape == "forearm") {
    m = Forearm(SizeAt(p.size, 0, 0.26), SizeAt(p.size, 1, 0.030), SizeAt(p.size, 2, 0.021),
                SizeAt(p.size, 3, 0.045), SizeAt(p.size, 4, 0.038));
  } else {
    throw MeshError("skin.shape '" + p.shape + "' is not a built-in shape");
  }
  Apply(p.transform, m);
  return m;
}

}  // namespace bleedsim
