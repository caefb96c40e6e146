// Taubin's λ|μ smoothing (1995) of the blood surface: a shrink step and an inflate step per pass,
// on the mesh's vertex neighbours; the normals become the area-weighted face normals.
#pragma once

#include <bleedsim/surface.h>

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace bleedsim::detail {

/// @brief Smoothing's adjacency (CSR: start, adj; fill a cursor per vertex) and vertex buffers,
/// kept from one frame's mesh to the next.
struct SmoothBuffers {
  std::vector<std::uint32_t> start, adj, fill;
  std::vector<Eigen::Vector3f> next;
};

/// @brief `passes` λ|μ passes over a closed, oriented mesh, then its normals from its faces.
void Smooth(SurfaceMesh& m, int passes, SmoothBuffers& b);

}  // namespace bleedsim::detail
