// Taubin's λ|μ smoothing (smooth.h).
#include "surface/smooth.h"

#include "core/parallel.h"

#include <Eigen/Geometry>

namespace bleedsim::detail {

// `b` keeps the buffers from one frame's mesh to the next (in the field cache): allocating and
// first touching a few megabytes afresh each frame took half of this function's time
// (3.6 → 1.7 ms a frame at 25,000 vertices).
void Smooth(SurfaceMesh& m, int passes, SmoothBuffers& b) {
  const std::size_t nv = m.vertices.size();
  auto& [start, adj, fill, next] = b;
  start.assign(nv + 1, 0);
  for (const auto& t : m.triangles) {
    for (int e = 0; e < 3; ++e) start[t[e] + 1] += 2;
  }
  for (std::size_t i = 0; i < nv; ++i) start[i + 1] += start[i];
  adj.resize(start[nv]);
  fill.assign(start.begin(), start.end() - 1);
  for (const auto& t : m.triangles) {
    for (int e = 0; e < 3; ++e) {
      adj[fill[t[e]]++] = t[(e + 1) % 3];
      adj[fill[t[e]]++] = t[(e + 2) % 3];
    }
  }
  next.resize(nv);
  for (int pass = 0; pass < 2 * passes; ++pass) {
    const float f = pass % 2 == 0 ? 0.5f : -0.53f;
    ParallelFor("surface_smooth", nv, [&](std::size_t i) {
      if (start[i + 1] == start[i]) {
        next[i] = m.vertices[i];
        return;
      }
      // The mean of the one ring: each neighbour once, as the corner after this vertex in one of
      // its triangles (the mesh is closed and oriented: every edge's two triangles run it both
      // ways), not twice with the corners before.
      Eigen::Vector3f mean = Eigen::Vector3f::Zero();
      for (std::uint32_t k = start[i]; k < start[i + 1]; k += 2) mean += m.vertices[adj[k]];
      mean /= static_cast<float>((start[i + 1] - start[i]) / 2);
      next[i] = m.vertices[i] + f * (mean - m.vertices[i]);
    });
    m.vertices.swap(next);
  }
  // A vertex's adjacency holds each of its triangles' other two corners in order: its
  // area-weighted normal is the sum of those triangles' cross products, vertex by vertex.
  ParallelFor("surface_normals", nv, [&](std::size_t i) {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    const Eigen::Vector3f& xi = m.vertices[i];
    for (std::uint32_t k = start[i]; k < start[i + 1]; k += 2) {
      sum += (m.vertices[adj[k]] - xi).cross(m.vertices[adj[k + 1]] - xi);
    }
    if (sum.squaredNorm() > 0) m.normals[i] = sum.normalized();
  });
}

}  // namespace bleedsim::detail
