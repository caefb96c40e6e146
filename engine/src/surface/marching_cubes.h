// Marching cubes [Lorensen & Cline 1987] over a sparse set of 8³-voxel bricks. The case table is
// built at start-up by tracing the zero crossings around each cube's faces, with every
// ambiguous face resolved by its corner signs alone (inside corners kept apart), so that
// neighbouring cubes always agree: the mesh is closed and manifold wherever φ is.
#pragma once

#include "core/parallel.h"

#include <bleedsim/surface.h>

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <type_traits>
#include <unordered_map>
#include <vector>

namespace bleedsim::detail {

/// @brief Triangles of each of the 256 cube cases, as cube-edge triples (−1 ends a list).
struct CubeCases {
  std::array<std::array<std::int8_t, 37>, 256> tris;  // up to 12 triangles
  static const CubeCases& Get();
};

/// @brief Cube corner k at (k & 1, k >> 1 & 1, k >> 2 & 1); edge e joins kEdgeCorners[e].
inline constexpr std::array<std::array<int, 2>, 12> kEdgeCorners = {{
    {0, 1}, {2, 3}, {4, 5}, {6, 7},   // along x
    {0, 2}, {1, 3}, {4, 6}, {5, 7},   // along y
    {0, 4}, {1, 5}, {2, 6}, {3, 7},   // along z
}};
inline constexpr std::array<int, 12> kEdgeAxis = {0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2};

inline constexpr int kBrick = 8;                      // voxels per brick side
inline constexpr int kSide = kBrick + 1;              // points per side, the +1 face included
inline constexpr int kPoints = kSide * kSide * kSide;
inline constexpr std::uint16_t kRowBits = (1u << kSide) - 1;  // a row's points
inline constexpr std::uint16_t kOwnBits = (1u << kBrick) - 1;  // a row's own points (not the +1 face)

using BrickKey = std::array<std::int64_t, 3>;

inline std::uint64_t PackKey(const BrickKey& b) {
  constexpr std::int64_t kBias = 1 << 20;
  return static_cast<std::uint64_t>((b[0] + kBias) & 0x1FFFFF) << 42 |
         static_cast<std::uint64_t>((b[1] + kBias) & 0x1FFFFF) << 21 |
         static_cast<std::uint64_t>((b[2] + kBias) & 0x1FFFFF);
}

/// @brief A brick's work in MarchBricks: its φ and hardening, its vertices and its triangles,
/// kept from one call to the next (see MarchBricks' `scratch`).
struct MarchBrick {
  std::uint64_t key = 0;          // PackKey of the brick these results are for
  bool kept = false;              // they are the last call's for it (false: buffers only)
  bool same = false;              // this call's φ and hardening at its own points are the last's
  bool unchanged = false;         // and its neighbours' too: its vertices and triangles are too
  std::uint8_t owners = 0;        // bit d: the brick at +(d & 1, d >> 1 & 1, d >> 2 & 1) exists
  std::array<std::uint32_t, 8> owner{};  // and its index among this call's bricks (0: its own)
  std::vector<float> phi, hard;
  // φ and hardening at its own points on its faces x = 0 (by k·8 + j), y = 0 (k·8 + i) and
  // z = 0 (j·8 + i): the far faces of the bricks below take theirs from there.
  std::array<std::array<std::array<float, 2>, kBrick * kBrick>, 3> faces{};
  std::vector<std::int32_t> vid;  // per own point and axis; −1 none
  std::vector<Eigen::Vector3f> x, n;
  std::vector<float> h;
  // Its triangles, each corner as the edge that holds its vertex: d << 11 | its index in owner
  // d's vid. They depend on the signs of φ at its points alone.
  std::vector<std::array<std::uint16_t, 3>> corners;
  std::uint32_t first = 0;        // global index of its first vertex
  bool crossed = false;           // φ changes sign among its points
  std::array<std::uint16_t, kSide * kSide> inside{};  // per row (k·9 + j), bit i: φ < 0 there
};

/// @brief Marches the bricks. `field.Evaluate(origin, phi, hardening)` fills phi[(k·9 + j)·9 + i]
/// with φ at grid point origin + (i, j, k) (origin = brick · 8, in voxels; point p lies at
/// p·voxel) and hardening[...] likewise (0 … 1); it is called from many threads at once. It may
/// return a bool: true where the values at the brick's own 8³ points are, to the bit, those it
/// gave for the same brick in the last call with the same `scratch`.
/// Vertex normals are ∇φ (central differences on the grid), hardening interpolated along edges.
/// @param scratch the bricks' buffers and results, kept from one call to the next (a stream of
/// frames: the allocations are made once, not each frame), or nullptr. A brick whose field and
/// whose neighbours' fields are the last call's keeps its vertices and triangles from there: the
/// mesh is the one built afresh, to the bit.
/// @param spare a mesh whose buffers the result takes (left empty), or nullptr.
template <class Field>
SurfaceMesh MarchBricks(const std::vector<BrickKey>& bricks, double voxel, const Field& field,
                        std::vector<MarchBrick>* scratch = nullptr, SurfaceMesh* spare = nullptr) {
  const CubeCases& cases = CubeCases::Get();
  const std::size_t nb = bricks.size();
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  index.reserve(nb * 2);
  for (std::size_t b = 0; b < nb; ++b) index.emplace(PackKey(bricks[b]), static_cast<std::uint32_t>(b));

  // Each brick takes the last call's entry for its key where there is one, else another's
  // buffers. Marked not kept until the whole call is through (an exception leaves none kept).
  using Local = MarchBrick;
  std::vector<Local> own;
  std::vector<Local>& local = scratch ? *scratch : own;
  std::vector<std::uint8_t> was_kept(nb, 0);
  {
    std::vector<Local> prev;
    prev.swap(local);
    std::unordered_map<std::uint64_t, std::uint32_t> prev_index;
    prev_index.reserve(prev.size() * 2);
    for (std::size_t p = 0; p < prev.size(); ++p) {
      if (prev[p].kept) prev_index.emplace(prev[p].key, static_cast<std::uint32_t>(p));
    }
    std::vector<std::uint8_t> taken(prev.size(), 0);
    local.resize(nb);
    std::vector<std::size_t> fresh;
    for (std::size_t b = 0; b < nb; ++b) {
      const std::uint64_t key = PackKey(bricks[b]);
      const auto it = prev_index.find(key);
      if (it == prev_index.end()) {
        fresh.push_back(b);
        continue;
      }
      local[b] = std::move(prev[it->second]);
      taken[it->second] = 1;
      was_kept[b] = 1;
    }
    std::size_t unused = 0;
    for (const std::size_t b : fresh) {
      while (unused < prev.size() && taken[unused]) ++unused;
      if (unused < prev.size()) local[b] = std::move(prev[unused++]);
      local[b].key = PackKey(bricks[b]);
    }
    for (Local& L : local) L.kept = false;
  }

  // Pass 1, per brick: φ; then a vertex on every crossing edge that starts at one of its own 8³
  // points (3 edges a point).
  ParallelFor("surface_phi", nb, [&](std::size_t b) {
    Local& L = local[b];
    L.phi.resize(kPoints);
    L.hard.assign(kPoints, 0.0f);
    const BrickKey o = {bricks[b][0] * kBrick, bricks[b][1] * kBrick, bricks[b][2] * kBrick};
    if constexpr (std::is_same_v<decltype(field.Evaluate(o, L.phi.data(), L.hard.data())), bool>) {
      L.same = field.Evaluate(o, L.phi.data(), L.hard.data()) && was_kept[b];
    } else {
      field.Evaluate(o, L.phi.data(), L.hard.data());
      L.same = false;
    }
    // Its own points on its three low faces, side by side for the neighbours below to read (read
    // from the whole brick, one point a row, they were a cache miss each: a third of the edges').
    for (int a = 0; a < kBrick; ++a) {
      for (int c = 0; c < kBrick; ++c) {
        const int at[3] = {(a * kSide + c) * kSide, a * kSide * kSide + c, a * kSide + c};
        for (int f = 0; f < 3; ++f) L.faces[f][a * kBrick + c] = {L.phi[at[f]], L.hard[at[f]]};
      }
    }
  });
  // A point on a brick's far faces belongs to the neighbour that has it among its own 8³: its
  // value is taken from there (where that brick exists), so that both see the same signs and
  // agree on which edges cross (summed in another order, a value near 0 could differ in sign).
  ParallelFor("surface_edges", nb, [&](std::size_t b) {
    Local& L = local[b];
    const Local* owner[8] = {&L};
    std::uint8_t owners = 1;
    bool neighbours_same = true;
    L.owner[0] = static_cast<std::uint32_t>(b);
    for (int d = 1; d < 8; ++d) {
      const auto it = index.find(PackKey({bricks[b][0] + (d & 1), bricks[b][1] + (d >> 1 & 1), bricks[b][2] + (d >> 2 & 1)}));
      if (it == index.end()) continue;
      owner[d] = &local[it->second];
      L.owner[d] = it->second;
      owners = static_cast<std::uint8_t>(owners | 1u << d);
      neighbours_same = neighbours_same && owner[d]->same;
    }
    // The same points with the same values as last time (own and neighbours'): the same edges.
    L.unchanged = L.same && neighbours_same && owners == L.owners;
    L.owners = owners;
    if (L.unchanged) return;
    L.x.clear();
    L.n.clear();
    L.h.clear();
    for (int k = 0; k < kSide; ++k) {
      for (int j = 0; j < kSide; ++j) {
        for (int i = k == kBrick || j == kBrick ? 0 : kBrick; i < kSide; ++i) {
          const int d = (i == kBrick) | (j == kBrick) << 1 | (k == kBrick) << 2;
          if (!owner[d]) continue;
          // The point in the owner, on its low x face where it is there, else its y or z face.
          const int oi = i % kBrick, oj = j % kBrick, ok = k % kBrick;
          const auto& value = oi == 0 ? owner[d]->faces[0][ok * kBrick + oj]
                              : oj == 0 ? owner[d]->faces[1][ok * kBrick + oi]
                                        : owner[d]->faces[2][oj * kBrick + oi];
          L.phi[(k * kSide + j) * kSide + i] = value[0];
          L.hard[(k * kSide + j) * kSide + i] = value[1];
        }
      }
    }
    const BrickKey o = {bricks[b][0] * kBrick, bricks[b][1] * kBrick, bricks[b][2] * kBrick};
    auto at = [&](int i, int j, int k) { return L.phi[(k * kSide + j) * kSide + i]; };
    // ∇φ at a grid point: central differences inside the brick's points, one-sided at its faces.
    auto grad = [&](int i, int j, int k) {
      const int p[3] = {i, j, k};
      Eigen::Vector3f g;
      for (int a = 0; a < 3; ++a) {
        int lo[3] = {i, j, k}, hi[3] = {i, j, k};
        lo[a] = std::max(0, p[a] - 1);
        hi[a] = std::min(kBrick, p[a] + 1);
        g[a] = (at(hi[0], hi[1], hi[2]) - at(lo[0], lo[1], lo[2])) / static_cast<float>(hi[a] - lo[a]);
      }
      return g;
    };
    // The inside points of each row along x, a bit each (bit i: φ < 0 at point i).
    std::uint16_t any = 0, all = kRowBits;
    for (int row = 0; row < kSide * kSide; ++row) {
      unsigned bits = 0;
      for (int i = 0; i < kSide; ++i) bits |= unsigned{L.phi[row * kSide + i] < 0} << i;
      L.inside[row] = static_cast<std::uint16_t>(bits);
      any = static_cast<std::uint16_t>(any | bits);
      all = static_cast<std::uint16_t>(all & bits);
    }
    // A brick whose points are all inside or all outside has no crossing edge, nor has any
    // cube of a neighbour that reaches its points (their edges there join its points).
    L.crossed = any != 0 && all != kRowBits;
    if (!L.crossed) return;
    // Only the crossing edges' entries are set, and only they are read.
    L.vid.resize(kBrick * kBrick * kBrick * 3);
    for (int k = 0; k < kBrick; ++k) {
      for (int j = 0; j < kBrick; ++j) {
        // The crossing edges that start at this row's own points, along each axis.
        const std::uint16_t row = L.inside[k * kSide + j];
        const std::uint16_t cross[3] = {static_cast<std::uint16_t>((row ^ (row >> 1)) & kOwnBits),
                                        static_cast<std::uint16_t>((row ^ L.inside[k * kSide + j + 1]) & kOwnBits),
                                        static_cast<std::uint16_t>((row ^ L.inside[(k + 1) * kSide + j]) & kOwnBits)};
        if ((cross[0] | cross[1] | cross[2]) == 0) continue;
        for (int i = 0; i < kBrick; ++i) {
          const int here = (k * kSide + j) * kSide + i;
          const float a = L.phi[here];
          const int next[3] = {here + 1, here + kSide, here + kSide * kSide};
          for (int axis = 0; axis < 3; ++axis) {
            if (!(cross[axis] >> i & 1)) continue;
            const float c = L.phi[next[axis]];
            const float t = std::clamp(a / (a - c), 0.0f, 1.0f);
            Eigen::Vector3d p(static_cast<double>(o[0] + i), static_cast<double>(o[1] + j),
                              static_cast<double>(o[2] + k));
            p[axis] += t;
            const int di = axis == 0, dj = axis == 1, dk = axis == 2;
            Eigen::Vector3f g = (1.0f - t) * grad(i, j, k) + t * grad(i + di, j + dj, k + dk);
            if (g.squaredNorm() < 1e-20f) g = Eigen::Vector3f::Unit(axis) * (c > a ? 1.0f : -1.0f);
            L.vid[((k * kBrick + j) * kBrick + i) * 3 + axis] = static_cast<std::int32_t>(L.x.size());
            L.x.push_back((p * voxel).cast<float>());
            L.n.push_back(g.normalized());
            L.h.push_back((1.0f - t) * L.hard[here] + t * L.hard[next[axis]]);
          }
        }
      }
    }
  });
  // Built in the spare mesh's buffers where one is given (their pages are already touched).
  SurfaceMesh mesh = spare ? std::move(*spare) : SurfaceMesh{};
  std::uint32_t total = 0;
  for (auto& L : local) {
    L.first = total;
    total += static_cast<std::uint32_t>(L.x.size());
  }
  mesh.vertices.resize(total);
  mesh.normals.resize(total);
  mesh.hardening.resize(total);
  ParallelFor("surface_gather", nb, [&](std::size_t b) {
    const Local& L = local[b];
    std::copy(L.x.begin(), L.x.end(), mesh.vertices.begin() + L.first);
    std::copy(L.n.begin(), L.n.end(), mesh.normals.begin() + L.first);
    std::copy(L.h.begin(), L.h.end(), mesh.hardening.begin() + L.first);
  });

  // Pass 2, per brick: the triangles of its own 8³ cubes, each corner the edge that holds its
  // vertex, in whichever brick owns that edge.
  ParallelFor("surface_triangles", nb, [&](std::size_t b) {
    Local& L = local[b];
    if (L.unchanged) return;
    L.corners.clear();
    if (!L.crossed) return;
    auto corner = [](int i, int j, int k, int axis) {
      const int d = (i >= kBrick) | (j >= kBrick) << 1 | (k >= kBrick) << 2;
      const int e = (((k % kBrick) * kBrick + j % kBrick) * kBrick + i % kBrick) * 3 + axis;
      return static_cast<std::uint16_t>(d << 11 | e);
    };
    for (int k = 0; k < kBrick; ++k) {
      for (int j = 0; j < kBrick; ++j) {
        // The cubes of a row take their corners from four rows of points.
        const std::uint16_t r[4] = {L.inside[k * kSide + j], L.inside[k * kSide + j + 1],
                                    L.inside[(k + 1) * kSide + j], L.inside[(k + 1) * kSide + j + 1]};
        if ((r[0] | r[1] | r[2] | r[3]) == 0 || (r[0] & r[1] & r[2] & r[3]) == kRowBits) continue;
        for (int i = 0; i < kBrick; ++i) {
          // Corner (dx, dy, dz) is bit dx + 2dy + 4dz.
          int c = 0;
          for (int q = 0; q < 4; ++q) c |= (r[q] >> i & 3) << (2 * q);
          if (c == 0 || c == 255) continue;
          const auto& list = cases.tris[c];
          for (int t = 0; list[t] >= 0; t += 3) {
            std::array<std::uint16_t, 3> tri{};
            for (int v = 0; v < 3; ++v) {
              const int e = list[t + v];
              const int start = kEdgeCorners[e][0];
              tri[v] = corner(i + (start & 1), j + (start >> 1 & 1), k + (start >> 2 & 1), kEdgeAxis[e]);
            }
            L.corners.push_back(tri);
          }
        }
      }
    }
  });
  std::vector<std::size_t> tri_first(nb + 1, 0);
  for (std::size_t b = 0; b < nb; ++b) tri_first[b + 1] = tri_first[b] + local[b].corners.size();
  mesh.triangles.resize(tri_first[nb]);
  std::atomic<bool> missing{false};
  ParallelFor("surface_gather_triangles", nb, [&](std::size_t b) {
    const Local& L = local[b];
    auto* out = mesh.triangles.data() + tri_first[b];
    for (const auto& tri : L.corners) {
      for (int v = 0; v < 3; ++v) {
        const int d = tri[v] >> 11;
        if (!(L.owners >> d & 1)) {
          missing = true;
          continue;
        }
        const Local& M = local[L.owner[d]];
        (*out)[v] = M.first + static_cast<std::uint32_t>(M.vid[tri[v] & 0x7FF]);
      }
      ++out;
    }
  });
  if (missing) throw std::logic_error("marching cubes: a crossing edge in a brick that does not exist");
  for (Local& L : local) L.kept = true;
  return mesh;
}

}  // namespace bleedsim::detail
