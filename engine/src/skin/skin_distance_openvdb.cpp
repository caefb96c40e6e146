// The skin's narrow-band distance field: OpenVDB's mesh-to-volume gives, on a sparse band of
// voxels, the closest triangle; queries then measure the exact distance to the few candidate
// triangles and sign it with angle-weighted pseudonormals (Bærentzen & Aanæs 2005).
// This is the only translation unit that includes OpenVDB (its headers are heavy).
#include <bleedsim/errors.h>
#include <bleedsim/skin.h>

#include <Eigen/Geometry>
#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <unordered_map>

namespace bleedsim {

struct Skin::Field {
  openvdb::math::Transform::Ptr transform;
  openvdb::FloatGrid::Ptr distance;   // signed for closed meshes, unsigned for open ones
  openvdb::Int32Grid::Ptr triangle;   // closest triangle per band voxel
  std::vector<Eigen::Vector3d> vertex_pseudo;        // per vertex
  std::vector<std::array<Eigen::Vector3d, 3>> edge_pseudo;  // per triangle edge (v_e, v_e+1)
  std::vector<std::uint8_t> vertex_on_rim;
  std::vector<std::array<int, 3>> across;  // per triangle edge: the triangle beyond, −1 on a rim
  std::vector<int> ring_begin, ring;       // per vertex: the triangles around it (CSR)
};

namespace {

enum class Feature { kFace, kEdge0, kEdge1, kEdge2, kVertex0, kVertex1, kVertex2 };

struct Closest {
  Eigen::Vector3d point;
  Feature feature;
};

// Closest point on triangle abc to p, with the feature it lies on (Ericson 2005, §5.1.5).
Closest ClosestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {a, Feature::kVertex0};
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {b, Feature::kVertex1};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return {a + d1 / (d1 - d3) * ab, Feature::kEdge0};
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {c, Feature::kVertex2};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return {a + d2 / (d2 - d6) * ac, Feature::kEdge2};
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    return {b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b), Feature::kEdge1};
  }
  const double denom = 1.0 / (va + vb + vc);
  return {a + ab * (vb * denom) + ac * (vc * denom), Feature::kFace};
}

std::uint64_t EdgeKey(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b));
  const auto hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}

}  // namespace

void TriangleMesh::Bounds(Eigen::Vector3d& lo, Eigen::Vector3d& hi) const {
  lo.setZero();
  hi.setZero();
  if (vertices.empty()) return;
  lo = hi = vertices[0].cast<double>();
  for (const auto& v : vertices) {
    lo = lo.cwiseMin(v.cast<double>());
    hi = hi.cwiseMax(v.cast<double>());
  }
}

Skin::Skin(TriangleMesh mesh, double voxel, double band) : band_(band) {
  if (!(voxel > 0) || !(band > voxel)) throw MeshError("skin field: voxel and band must be > 0");
  // Drop degenerate triangles and check what is left.
  const auto nv = static_cast<int>(mesh.vertices.size());
  std::vector<Eigen::Vector3i> kept;
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    if (t.minCoeff() < 0 || t.maxCoeff() >= nv) {
      throw MeshError("skin mesh: a triangle refers to a vertex that does not exist");
    }
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d n = (mesh.vertices[t[1]].cast<double>() - a)
                                  .cross(mesh.vertices[t[2]].cast<double>() - a);
    if (!n.allFinite()) throw MeshError("skin mesh: a vertex is NaN or infinite");
    if (n.norm() > 1e-18) {
      kept.push_back(t);
      area += 0.5 * n.norm();
    }
  }
  if (kept.empty()) {
    throw MeshError(mesh.triangles.empty() ? "skin mesh is empty: no triangles"
                                           : "skin mesh is degenerate: every triangle has zero area");
  }
  mesh.triangles = std::move(kept);
  // Refuse fields that would need absurd memory: band voxels ≈ area / voxel² × band width.
  const double voxels = area / (voxel * voxel) * (2.0 * band / voxel + 2.0);
  if (voxels * 8.0 > 2.0 * 1024 * 1024 * 1024) {
    throw MeshError("skin mesh would need about " + std::to_string(voxels * 8.0 / 1e9) +
                    " GB of distance field at voxel " + std::to_string(voxel) +
                    " m; scale the mesh or raise skin.voxel");
  }
  mesh_ = std::move(mesh);
  field_ = std::make_unique<Field>();

  // Face normals, edge adjacency, rims and pseudonormals.
  const std::size_t nt = mesh_.triangles.size();
  face_normals_.resize(nt);
  rim_edges_.assign(nt, 0);
  std::unordered_map<std::uint64_t, std::array<int, 3>> edges;  // key -> {count, tri, tri}
  edges.reserve(nt * 2);
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh_.triangles[f];
    const Eigen::Vector3d a = mesh_.vertices[t[0]].cast<double>();
    face_normals_[f] = (mesh_.vertices[t[1]].cast<double>() - a)
                           .cross(mesh_.vertices[t[2]].cast<double>() - a)
                           .normalized();
    for (int e = 0; e < 3; ++e) {
      auto& slot = edges[EdgeKey(t[e], t[(e + 1) % 3])];
      if (slot[0] < 2) slot[1 + slot[0]] = static_cast<int>(f);
      ++slot[0];
    }
  }
  field_->vertex_pseudo.assign(mesh_.vertices.size(), Eigen::Vector3d::Zero());
  field_->vertex_on_rim.assign(mesh_.vertices.size(), 0);
  field_->edge_pseudo.resize(nt);
  field_->across.assign(nt, {-1, -1, -1});
  closed_ = true;
  slide_turn_ = slide_valley_turn_ = 0.0;
  double valley_turn = 0.0, ridge_turn = 0.0;  // as wound; the winding is checked below
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh_.triangles[f];
    for (int e = 0; e < 3; ++e) {
      const auto& slot = edges[EdgeKey(t[e], t[(e + 1) % 3])];
      if (slot[0] == 1) {
        slide_turn_ = 1.0;  // sliding off the sheet's edge, the closest point turns round it
        rim_edges_[f] |= static_cast<std::uint8_t>(1u << e);
        field_->vertex_on_rim[t[e]] = field_->vertex_on_rim[t[(e + 1) % 3]] = 1;
        closed_ = false;
        field_->edge_pseudo[f][e] = face_normals_[f];
      } else {
        if (slot[0] > 2) closed_ = false;
        const int other = slot[1] == static_cast<int>(f) ? slot[2] : slot[1];
        field_->edge_pseudo[f][e] = (face_normals_[f] + face_normals_[other]).normalized();
        if (slot[0] == 2) field_->across[f][e] = other;
        // How fast sliding across this edge changes the distance to the skin, per unit of sliding
        // speed: the sine of the faces' angle. Into a valley (the other face rises above this
        // one's plane on its outside) the particle closes on the next face; over a ridge it
        // leaves the skin behind.
        // Faces more than a right angle apart (a blade's edge, a crack) turn the closest point by
        // up to a right angle too.
        const double turn = slot[0] != 2 || face_normals_[f].dot(face_normals_[other]) < 0.0
                                ? 1.0
                                : face_normals_[f].cross(face_normals_[other]).norm();
        const auto& o = mesh_.triangles[other];
        const int apex = o[0] != t[e] && o[0] != t[(e + 1) % 3] ? o[0] : o[1] != t[e] && o[1] != t[(e + 1) % 3] ? o[1] : o[2];
        const bool valley = face_normals_[f].dot((mesh_.vertices[apex] - mesh_.vertices[t[e]]).cast<double>()) > 0.0;
        slide_turn_ = std::max(slide_turn_, turn);
        if (valley || slot[0] > 2) valley_turn = std::max(valley_turn, turn);
        if (!valley || slot[0] > 2) ridge_turn = std::max(ridge_turn, turn);
      }
      // Angle-weighted vertex pseudonormal.
      const Eigen::Vector3d p0 = mesh_.vertices[t[e]].cast<double>();
      const Eigen::Vector3d u = (mesh_.vertices[t[(e + 1) % 3]].cast<double>() - p0).normalized();
      const Eigen::Vector3d w = (mesh_.vertices[t[(e + 2) % 3]].cast<double>() - p0).normalized();
      const double angle = std::acos(std::clamp(u.dot(w), -1.0, 1.0));
      field_->vertex_pseudo[t[e]] += angle * face_normals_[f];
    }
  }
  // An open sheet has blood on both sides: its ridges are valleys seen from the other one. A
  // closed skin's valleys are its valleys as seen from outside: wound inward (a negative volume),
  // what the faces call ridges are.
  double volume = 0.0;
  for (const auto& t : mesh_.triangles) {
    volume += mesh_.vertices[t[0]].cast<double>().dot(
        mesh_.vertices[t[1]].cast<double>().cross(mesh_.vertices[t[2]].cast<double>()));
  }
  slide_valley_turn_ = !closed_ ? std::max(valley_turn, ridge_turn) : volume >= 0.0 ? valley_turn : ridge_turn;
  for (auto& n : field_->vertex_pseudo) {
    if (n.norm() > 0) n.normalize();
  }
  field_->ring_begin.assign(mesh_.vertices.size() + 1, 0);
  for (const auto& t : mesh_.triangles) {
    for (int e = 0; e < 3; ++e) ++field_->ring_begin[t[e] + 1];
  }
  for (std::size_t v = 0; v < mesh_.vertices.size(); ++v) {
    field_->ring_begin[v + 1] += field_->ring_begin[v];
  }
  field_->ring.resize(3 * nt);
  {
    std::vector<int> fill(field_->ring_begin.begin(), field_->ring_begin.end() - 1);
    for (std::size_t f = 0; f < nt; ++f) {
      for (int e = 0; e < 3; ++e) field_->ring[fill[mesh_.triangles[f][e]]++] = static_cast<int>(f);
    }
  }

  // Voxelise the band with OpenVDB; closed meshes get a signed field (inside known everywhere).
  static std::once_flag init;
  std::call_once(init, [] { openvdb::initialize(); });
  field_->transform = openvdb::math::Transform::createLinearTransform(voxel);
  std::vector<openvdb::Vec3s> points(mesh_.vertices.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& v = mesh_.vertices[i];
    points[i] = field_->transform->worldToIndex(openvdb::Vec3d(v.x(), v.y(), v.z()));
  }
  std::vector<openvdb::Vec3I> tris(nt);
  for (std::size_t f = 0; f < nt; ++f) {
    const auto& t = mesh_.triangles[f];
    tris[f] = openvdb::Vec3I(static_cast<unsigned>(t[0]), static_cast<unsigned>(t[1]),
                             static_cast<unsigned>(t[2]));
  }
  openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec3I> adapter(points, tris);
  field_->triangle = openvdb::Int32Grid::create();
  const auto band_voxels = static_cast<float>(band / voxel + 1.0);
  const int flags = closed_ ? 0 : openvdb::tools::UNSIGNED_DISTANCE_FIELD;
  field_->distance = openvdb::tools::meshToVolume<openvdb::FloatGrid>(
      adapter, *field_->transform, band_voxels, band_voxels, flags, field_->triangle.get());
}

Skin::~Skin() = default;

std::size_t Skin::FieldBytes() const {
  return field_->distance->memUsage() + field_->triangle->memUsage();
}

SkinSample Skin::Query(const Eigen::Vector3d& p) const {
  SkinVoxelMemo memo;
  return Query(p, memo);
}

SkinSample Skin::Query(const Eigen::Vector3d& p, SkinVoxelMemo& memo) const {
  SkinSample out;
  const openvdb::Vec3d ip = field_->transform->worldToIndex(openvdb::Vec3d(p.x(), p.y(), p.z()));
  const openvdb::Coord base(static_cast<int>(std::floor(ip.x())), static_cast<int>(std::floor(ip.y())),
                            static_cast<int>(std::floor(ip.z())));
  // The corner nearest p (rounding takes the floor or the one above it on each axis).
  const openvdb::Coord nearest(static_cast<int>(std::lround(ip.x())), static_cast<int>(std::lround(ip.y())),
                               static_cast<int>(std::lround(ip.z())));
  const int nearest_corner = (nearest.x() - base.x()) | (nearest.y() - base.y()) << 1 | (nearest.z() - base.z()) << 2;
  if (memo.voxel != std::array<int, 3>{base.x(), base.y(), base.z()}) {
    memo.voxel[0] = std::numeric_limits<int>::min();
    openvdb::tree::ValueAccessor<const openvdb::Int32Tree, false> acc(field_->triangle->tree());
    // Most particles in flight are far from the skin: when the voxel holding p lies outside the
    // band (which is two voxels wider than any caller needs), so do its neighbours' candidates,
    // and the other corners are not looked up (nor kept).
    int probe = 0;
    if (acc.probeValue(nearest, probe)) {
      memo.in_band = 0;
      for (int c = 0; c < 8; ++c) {
        int& tri = memo.corner_triangle[static_cast<std::size_t>(c)];
        if (acc.probeValue(base.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1), tri)) {
          memo.in_band = static_cast<std::uint8_t>(memo.in_band | 1 << c);
        }
      }
      memo.voxel = {base.x(), base.y(), base.z()};
    }
  }
  std::array<int, 8> candidates{};
  int ncand = 0;
  const bool in_band = memo.voxel[0] != std::numeric_limits<int>::min() && (memo.in_band >> nearest_corner & 1);
  for (int c = 0; in_band && c < 8; ++c) {
    if (!(memo.in_band >> c & 1)) continue;
    const int tri = memo.corner_triangle[static_cast<std::size_t>(c)];
    if (std::find(candidates.begin(), candidates.begin() + ncand, tri) == candidates.begin() + ncand) {
      candidates[ncand++] = tri;
    }
  }
  if (ncand == 0) {
    // Far from the skin: only the sign is known, and only for a closed mesh.
    openvdb::tree::ValueAccessor<const openvdb::FloatTree, false> dacc(field_->distance->tree());
    const bool inside = closed_ && dacc.getValue(base) < 0.0f;
    out.distance = inside ? -band_ : band_;
    return out;
  }
  double best = std::numeric_limits<double>::max();
  int best_tri = -1;
  Closest best_c{Eigen::Vector3d::Zero(), Feature::kFace};
  auto consider = [&](int tri) {
    const auto& t = mesh_.triangles[tri];
    const Closest c = ClosestOnTriangle(p, mesh_.vertices[t[0]].cast<double>(),
                                        mesh_.vertices[t[1]].cast<double>(),
                                        mesh_.vertices[t[2]].cast<double>());
    const double d2 = (p - c.point).squaredNorm();
    if (d2 < best) {
      best = d2;
      best_tri = tri;
      best_c = c;
      return true;
    }
    return false;
  };
  for (int k = 0; k < ncand; ++k) consider(candidates[k]);
  // The voxel corners' closest triangles are close to p's, not always it: walk on across the
  // edge or around the vertex the closest point lies on until nothing is closer.
  for (int iter = 0; iter < 64; ++iter) {
    bool improved = false;
    const int tri = best_tri;
    const auto feature = best_c.feature;
    if (feature == Feature::kFace) break;
    if (feature == Feature::kEdge0 || feature == Feature::kEdge1 || feature == Feature::kEdge2) {
      const int other = field_->across[tri][static_cast<int>(feature) - static_cast<int>(Feature::kEdge0)];
      if (other >= 0) improved = consider(other);
    } else {
      const int v = mesh_.triangles[tri][static_cast<int>(feature) - static_cast<int>(Feature::kVertex0)];
      for (int k = field_->ring_begin[v]; k < field_->ring_begin[v + 1]; ++k) {
        improved = consider(field_->ring[k]) || improved;
      }
    }
    if (!improved) break;
  }
  const auto& t = mesh_.triangles[best_tri];
  Eigen::Vector3d pseudo;
  bool rim = false;
  switch (best_c.feature) {
    case Feature::kFace: pseudo = face_normals_[best_tri]; break;
    case Feature::kEdge0:
    case Feature::kEdge1:
    case Feature::kEdge2: {
      const int e = static_cast<int>(best_c.feature) - static_cast<int>(Feature::kEdge0);
      pseudo = field_->edge_pseudo[best_tri][e];
      rim = (rim_edges_[best_tri] >> e) & 1;
      break;
    }
    default: {
      const int v = t[static_cast<int>(best_c.feature) - static_cast<int>(Feature::kVertex0)];
      pseudo = field_->vertex_pseudo[v];
      rim = field_->vertex_on_rim[v] != 0;
      break;
    }
  }
  const Eigen::Vector3d delta = p - best_c.point;
  const double dist = std::sqrt(best);
  const double sign = delta.dot(rim ? face_normals_[best_tri] : pseudo) < 0.0 ? -1.0 : 1.0;
  out.near = dist < band_;
  out.on_rim = rim;
  out.distance = sign * dist;
  if (best_c.feature == Feature::kFace) {
    out.normal = face_normals_[best_tri];
  } else if (dist > 1e-12) {
    out.normal = rim ? Eigen::Vector3d(delta / dist) : Eigen::Vector3d(sign * delta / dist);
  } else {
    out.normal = pseudo;
  }
  if (!out.near) out.distance = sign * band_;
  return out;
}

}  // namespace bleedsim
