// The blood surface of paper §2.5: the particle-based distance field of Zhu & Bridson 2005,
// φ(p) = |p − x̄(p)| − r, x̄ the mean of particle positions weighted by k(s) = (1 − s²)³,
// s = |p − x_i|/R, splatted from each particle onto the grid points of the bricks its support
// reaches (never a dense grid), clipped inside the skin, and marched at φ = 0.
#include "surface/marching_cubes.h"
#include "surface/smooth.h"
#include "surface/splat.h"

#include "core/cpu.h"

#include <bleedsim/errors.h>
#include <bleedsim/skin.h>

#include <tbb/parallel_sort.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <string>
#include <unordered_map>

namespace bleedsim {
namespace {

using detail::BrickKey;
using detail::kBrick;
using detail::kPoints;
using detail::kSide;

std::int64_t Floor(double v) { return static_cast<std::int64_t>(std::floor(v)); }

// A particle's bits, mixed (splitmix64's finaliser) so that a sum over particles is a signature
// of the set regardless of order.
std::uint64_t Mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Particles sorted by cell of size R, with a table from cell to its range.
struct CellIndex {
  double cell;
  std::vector<Eigen::Vector3f> x;
  std::vector<float> h;
  std::vector<std::uint64_t> mixed;  // each particle's bits mixed (Mix): summed, a set's signature
  // The occupied cells' keys, ascending (z fastest: a row of cells along z is a run of keys and
  // of particles), and where each one's particles start; starts has one entry more.
  std::vector<std::uint64_t> keys;
  std::vector<std::uint32_t> starts;

  /// @param only the indices of the particles to take (nullptr: all).
  CellIndex(const std::vector<Eigen::Vector3d>& pos, const std::vector<float>& hard, double c,
            const std::vector<std::uint32_t>* only = nullptr)
      : cell(c) {
    // By cell, then by position and hardening: a cell's particles sum in the same order whatever
    // their indices (the store's order changes), so the same particles give the same φ to the bit.
    struct Keyed {
      std::uint64_t cell, xy, z;
      std::uint32_t i;
      bool operator<(const Keyed& o) const {
        return cell != o.cell ? cell < o.cell : xy != o.xy ? xy < o.xy : z != o.z ? z < o.z : i < o.i;
      }
    };
    const std::size_t n = only ? only->size() : pos.size();
    std::vector<Keyed> keyed(n);
    detail::ParallelFor("surface_cells", n, [&](std::size_t k) {
      const std::size_t i = only ? (*only)[k] : k;
      const Eigen::Vector3f p = pos[i].cast<float>();
      keyed[k] = {detail::PackKey({Floor(pos[i].x() / cell), Floor(pos[i].y() / cell), Floor(pos[i].z() / cell)}),
                  std::uint64_t{std::bit_cast<std::uint32_t>(p.x())} << 32 | std::bit_cast<std::uint32_t>(p.y()),
                  std::uint64_t{std::bit_cast<std::uint32_t>(p.z())} << 32 |
                      std::bit_cast<std::uint32_t>(hard.empty() ? 0.0f : hard[i]),
                  static_cast<std::uint32_t>(i)};
    });
    tbb::parallel_sort(keyed.begin(), keyed.end());
    x.resize(n);
    h.assign(n, 0.0f);
    mixed.resize(n);
    detail::ParallelFor("surface_cells_fill", n, [&](std::size_t k) {
      x[k] = pos[keyed[k].i].cast<float>();
      if (!hard.empty()) h[k] = hard[keyed[k].i];
      mixed[k] = Mix(Mix(keyed[k].xy) ^ keyed[k].z);  // the position's and hardening's bits
    });
    for (std::size_t k = 0; k < keyed.size(); ++k) {
      if (k == 0 || keyed[k].cell != keyed[k - 1].cell) {
        keys.push_back(keyed[k].cell);
        starts.push_back(static_cast<std::uint32_t>(k));
      }
    }
    starts.push_back(static_cast<std::uint32_t>(keyed.size()));
    IndexRows();
  }

  std::size_t Cells() const { return keys.size(); }

  /// @brief The particles of the cells (cx, cy, z0 … z1): one run of the sorted particles.
  std::pair<std::uint32_t, std::uint32_t> Row(std::int64_t cx, std::int64_t cy, std::int64_t z0, std::int64_t z1) const {
    auto first = keys.begin(), last = keys.end();
    if (!rows.empty()) {
      // The row's own cells, from the table (none outside its box).
      if (cx < row_x0 || cx >= row_x0 + row_nx || cy < row_y0 || cy >= row_y0 + row_ny) return {0, 0};
      const auto [b, e] = rows[static_cast<std::size_t>((cx - row_x0) * row_ny + (cy - row_y0))];
      first = keys.begin() + b;
      last = keys.begin() + e;
    }
    const auto a = std::lower_bound(first, last, detail::PackKey({cx, cy, z0}));
    const auto b = std::upper_bound(a, last, detail::PackKey({cx, cy, z1}));
    return {starts[a - keys.begin()], starts[b - keys.begin()]};
  }

 private:
  // Where each row of cells along z (cx, cy) starts and ends among the keys, in a table over the
  // cells' box in x and y: a brick asks for about fifty rows, which a search over all the keys
  // (a dozen mispredicted branches each) made a tenth of the surface's time. Left empty (the
  // search over all the keys) where the box is too sparse for a table.
  void IndexRows() {
    if (keys.empty()) return;
    constexpr std::int64_t kBias = 1 << 20;
    auto axis = [&](std::uint64_t key, int shift) { return static_cast<std::int64_t>(key >> shift & 0x1FFFFF) - kBias; };
    std::int64_t x1 = axis(keys.back(), 42), y0 = axis(keys[0], 21), y1 = y0;
    row_x0 = axis(keys[0], 42);
    for (const std::uint64_t k : keys) {
      y0 = std::min(y0, axis(k, 21));
      y1 = std::max(y1, axis(k, 21));
    }
    row_y0 = y0;
    row_nx = x1 - row_x0 + 1;
    row_ny = y1 - y0 + 1;
    const auto table = static_cast<std::size_t>(row_nx * row_ny);
    if (table > 16 * keys.size() + 4096) return;
    rows.assign(table, {0, 0});
    for (std::size_t c = 0; c < keys.size();) {
      const std::uint64_t row = keys[c] >> 21;
      std::size_t e = c + 1;
      while (e < keys.size() && keys[e] >> 21 == row) ++e;
      rows[static_cast<std::size_t>((axis(keys[c], 42) - row_x0) * row_ny + (axis(keys[c], 21) - row_y0))] = {
          static_cast<std::uint32_t>(c), static_cast<std::uint32_t>(e)};
      c = e;
    }
  }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> rows;
  std::int64_t row_x0 = 0, row_y0 = 0, row_nx = 0, row_ny = 0;
};

}  // namespace


struct SurfaceFieldCache::State {
  struct Entry {
    std::uint64_t signature = 0;
    std::vector<float> phi, hard;
  };
  SurfaceOptions options;
  const Skin* skin = nullptr;
  std::unordered_map<std::uint64_t, Entry> entries;  // by the brick's origin's key
  // The still particles' share of the sums of a brick that moving ones reach too: Σw, Σw·x,
  // Σw·y, Σw·z, Σw·h at its points, one after the other, with the still set's signature.
  struct StillSums {
    std::uint64_t signature = 0;
    std::vector<float> sums;
  };
  std::unordered_map<std::uint64_t, StillSums> still_sums;
  std::vector<std::pair<std::uint64_t, StillSums>> fresh_still;
  // The skin's clip of φ at a brick's points, −(d + skin_overlap), −∞ where the skin does not
  // clip, NaN not yet asked: the skin does not move, so a point's query is made once.
  std::unordered_map<std::uint64_t, std::vector<float>> clips;
  std::mutex fresh_mutex;
  std::vector<std::pair<std::uint64_t, Entry>> fresh;  // evaluated in this extraction
  std::vector<std::pair<std::uint64_t, std::vector<float>>> fresh_clips;
  std::vector<detail::MarchBrick> march;  // the marching's per-brick buffers, kept
  detail::SmoothBuffers smooth;           // and smoothing's
  SurfaceMesh spare;                      // a mesh handed back, whose buffers the next one takes
  std::vector<std::uint64_t> still_used;    // bricks whose still sums this extraction took
  std::vector<std::uint64_t> still_remade;  // and those it made anew in place
  std::atomic<std::size_t> evaluated{0};    // bricks whose φ this extraction computed
  std::size_t reused = 0, bricks = 0, reused_still = 0, mesh_kept = 0;
};

SurfaceFieldCache::SurfaceFieldCache() : state(std::make_unique<State>()) {}
SurfaceFieldCache::~SurfaceFieldCache() = default;
std::size_t SurfaceFieldCache::Reused() const { return state->reused; }
std::size_t SurfaceFieldCache::ReusedStill() const { return state->reused_still; }
std::size_t SurfaceFieldCache::MeshKept() const { return state->mesh_kept; }
std::size_t SurfaceFieldCache::Bricks() const { return state->bricks; }
void SurfaceFieldCache::Recycle(SurfaceMesh&& old) { state->spare = std::move(old); }
void SurfaceFieldCache::Clear() {
  state->entries.clear();
  state->march.clear();
  state->still_sums.clear();
  state->clips.clear();
  state->reused = state->bricks = state->reused_still = state->mesh_kept = 0;
}

namespace {

// The kernel-weighted sums at a brick's points: Σw, Σw·x, Σw·y, Σw·z, Σw·h, one after the other.
using Sums = std::array<float, 5 * kPoints>;

struct ParticleField {
  const CellIndex& moving;
  const CellIndex& still;  // particles the caller expects to stay put (scab); may be empty
  const SurfaceOptions& o;
  const Skin* skin;
  SurfaceFieldCache::State* cache = nullptr;

  using Ranges = std::vector<std::pair<std::uint32_t, std::uint32_t>>;

  // φ at the brick's own points; those on its far faces are left far (their sums empty): they
  // are the neighbours' own, which the marching takes from there, and where no neighbour brick
  // exists no particle reaches them (the bricks cover every support by a voxel more). True where
  // they are the last extraction's (the cache's) for the brick.
  bool Evaluate(const BrickKey& origin, float* phi, float* hard) const {
    thread_local Ranges moving_ranges, still_ranges;
    thread_local Sums sums;
    CellsInReach(moving, origin, moving_ranges);
    CellsInReach(still, origin, still_ranges);
    const Eigen::Vector3d lo = Eigen::Vector3d(double(origin[0]), double(origin[1]), double(origin[2])) * o.voxel;
    if (!cache) {
      sums.fill(0.0f);
      Splat(still, still_ranges, lo, sums);
      Splat(moving, moving_ranges, lo, sums);
      Finish(origin, lo, sums, phi, hard);
      return false;
    }
    // The brick's φ depends on the particles within reach alone: the same ones, at the same
    // bits and in the same sets, give the same φ as last time.
    const std::uint64_t key = detail::PackKey(origin);
    const std::uint64_t still_signature = Signature(still, still_ranges);
    const std::uint64_t signature = Mix(still_signature) ^ Signature(moving, moving_ranges);
    const auto entry = cache->entries.find(key);
    if (entry != cache->entries.end() && entry->second.signature == signature) {
      std::memcpy(phi, entry->second.phi.data(), sizeof(float) * kPoints);
      std::memcpy(hard, entry->second.hard.data(), sizeof(float) * kPoints);
      return true;
    }
    // Where moving blood passes over still scab, the scab's share is kept apart and taken from
    // the last extraction while the scab within reach is the same.
    const auto kept = still_ranges.empty() ? cache->still_sums.end() : cache->still_sums.find(key);
    if (kept != cache->still_sums.end() && kept->second.signature == still_signature) {
      std::copy(kept->second.sums.begin(), kept->second.sums.end(), sums.begin());
      if (!moving_ranges.empty()) {
        const std::lock_guard<std::mutex> lock(cache->fresh_mutex);
        cache->still_used.push_back(key);
      }
    } else {
      sums.fill(0.0f);
      Splat(still, still_ranges, lo, sums);
      if (!still_ranges.empty() && !moving_ranges.empty()) {
        // A brick's entries are its own during the extraction (each brick is evaluated once):
        // one already kept is overwritten where it is, a new one is merged after.
        if (kept != cache->still_sums.end()) {
          kept->second.signature = still_signature;
          std::copy(sums.begin(), sums.end(), kept->second.sums.begin());
          const std::lock_guard<std::mutex> lock(cache->fresh_mutex);
          cache->still_remade.push_back(key);
        } else {
          SurfaceFieldCache::State::StillSums made{still_signature, std::vector<float>(sums.begin(), sums.end())};
          const std::lock_guard<std::mutex> lock(cache->fresh_mutex);
          cache->fresh_still.emplace_back(key, std::move(made));
        }
      }
    }
    Splat(moving, moving_ranges, lo, sums);
    Finish(origin, lo, sums, phi, hard);
    ++cache->evaluated;
    if (entry != cache->entries.end()) {
      entry->second.signature = signature;
      std::memcpy(entry->second.phi.data(), phi, sizeof(float) * kPoints);
      std::memcpy(entry->second.hard.data(), hard, sizeof(float) * kPoints);
      return false;
    }
    SurfaceFieldCache::State::Entry made{signature, std::vector<float>(phi, phi + kPoints),
                                         std::vector<float>(hard, hard + kPoints)};
    const std::lock_guard<std::mutex> lock(cache->fresh_mutex);
    cache->fresh.emplace_back(key, std::move(made));
    return false;
  }

  // Order-free: a sum over the particles' mixed bits.
  static std::uint64_t Signature(const CellIndex& cells, const Ranges& ranges) {
    std::uint64_t signature = 0;
    for (const auto& [b, e] : ranges) {
      for (std::uint32_t p = b; p < e; ++p) signature += cells.mixed[p];
    }
    return signature;
  }

  // The sorted particles' runs of the occupied cells within R of the brick, a row of cells each.
  void CellsInReach(const CellIndex& cells, const BrickKey& origin, Ranges& out) const {
    out.clear();
    if (cells.keys.empty()) return;
    const double v = o.voxel, R = o.support;
    const Eigen::Vector3d lo = Eigen::Vector3d(double(origin[0]), double(origin[1]), double(origin[2])) * v;
    const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(kBrick * v);
    const BrickKey c0 = {Floor((lo.x() - R) / cells.cell), Floor((lo.y() - R) / cells.cell), Floor((lo.z() - R) / cells.cell)};
    const BrickKey c1 = {Floor((hi.x() + R) / cells.cell), Floor((hi.y() + R) / cells.cell), Floor((hi.z() + R) / cells.cell)};
    for (std::int64_t cx = c0[0]; cx <= c1[0]; ++cx) {
      for (std::int64_t cy = c0[1]; cy <= c1[1]; ++cy) {
        const auto run = cells.Row(cx, cy, c0[2], c1[2]);
        if (run.first < run.second) out.push_back(run);
      }
    }
  }

  // The brick's points along each axis (float, as the particles), and the kernel's reach.
  detail::SplatGrid Grid(const Eigen::Vector3d& lo) const {
    detail::SplatGrid grid;
    grid.r = static_cast<float>(o.support);
    grid.inv_r2 = static_cast<float>(1.0 / (o.support * o.support));
    grid.inv_voxel = static_cast<float>(1.0 / o.voxel);
    for (int a = 0; a < 3; ++a) {
      grid.lo[a] = static_cast<float>(lo[a]);
      for (int i = 0; i < kSide; ++i) grid.g[a][i] = static_cast<float>(lo[a] + i * o.voxel);
    }
    return grid;
  }

  // Adds the particles' kernel weights to the sums at the brick's points within R of each.
  void Splat(const CellIndex& cells, const Ranges& ranges, const Eigen::Vector3d& lo, Sums& sums) const {
    if (ranges.empty()) return;
    const detail::SplatGrid grid = Grid(lo);
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    const bool avx2 = detail::CpuHasAvx2();
#endif
    for (const auto& [b, e] : ranges) {
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
      if (avx2) {
        detail::SplatRunAvx2(cells.x.data() + b, cells.h.data() + b, e - b, grid, sums.data());
        continue;
      }
#endif
      detail::SplatRunPortable(cells.x.data() + b, cells.h.data() + b, e - b, grid, sums.data());
    }
  }

  // φ and hardening from the sums, clipped by the skin.
  void Finish(const BrickKey& origin, const Eigen::Vector3d& lo, const Sums& sums, float* phi, float* hard) const {
    const double v = o.voxel, R = o.support;
    const float* w = sums.data();
    // The clip values of this brick's points: kept in the cache (this brick's entry is this
    // thread's alone during the extraction; a new one is merged after it), else asked each time.
    std::vector<float>* clip = nullptr;
    thread_local std::vector<float> fresh_clip;
    bool fresh = false;
    if (skin && cache) {
      const std::uint64_t key = detail::PackKey(origin);
      if (const auto it = cache->clips.find(key); it != cache->clips.end()) {
        clip = &it->second;
      } else {
        fresh_clip.assign(kPoints, std::numeric_limits<float>::quiet_NaN());
        clip = &fresh_clip;
        fresh = true;
      }
    }
    const float r = static_cast<float>(o.radius), far = static_cast<float>(R);
    const detail::SplatGrid grid = Grid(lo);
    // The own points, a row of 8 to a register where the CPU has AVX2 (the same values).
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    if (detail::CpuHasAvx2()) {
      detail::FinishRowsAvx2(w, grid, r, far, phi, hard);
    } else
#endif
    {
      detail::FinishRowsPortable(w, grid, r, far, phi, hard);
    }
    // The far faces hold no sums (the splats reach the own points alone): no particle reaches
    // them in this brick, they are the neighbours' own.
    for (int k = 0; k < kSide; ++k) {
      for (int j = 0; j < kSide; ++j) {
        for (int i = k == kBrick || j == kBrick ? 0 : kBrick; i < kSide; ++i) phi[(k * kSide + j) * kSide + i] = far;
      }
    }
    // Blood goes no farther than skin_overlap into the skin.
    if (!skin) return;
    for (int k = 0; k < kBrick; ++k) {
      for (int j = 0; j < kBrick; ++j) {
        for (int i = 0; i < kBrick; ++i) {
          const int at = (k * kSide + j) * kSide + i;
          if (!(w[at] > 0.0f) || phi[at] >= static_cast<float>(v)) continue;
          float limit = clip ? (*clip)[at] : std::numeric_limits<float>::quiet_NaN();
          if (std::isnan(limit)) {
            const SkinSample q = skin->Query(Eigen::Vector3d(grid.g[0][i], grid.g[1][j], grid.g[2][k]));
            limit = q.near && !q.on_rim ? static_cast<float>(-(q.distance + o.skin_overlap))
                                        : -std::numeric_limits<float>::infinity();
            if (clip) (*clip)[at] = limit;
          }
          phi[at] = std::max(phi[at], limit);
        }
      }
    }
    if (fresh) {
      const std::lock_guard<std::mutex> lock(cache->fresh_mutex);
      cache->fresh_clips.emplace_back(detail::PackKey(origin), fresh_clip);
    }
  }
};

}  // namespace

double SurfaceMesh::Area() const {
  double a = 0.0;
  for (const auto& t : triangles) {
    a += 0.5 * (vertices[t[1]] - vertices[t[0]]).cast<double>().cross((vertices[t[2]] - vertices[t[0]]).cast<double>()).norm();
  }
  return a;
}

double SurfaceMesh::Volume() const {
  double v = 0.0;
  for (const auto& t : triangles) {
    v += vertices[t[0]].cast<double>().dot(vertices[t[1]].cast<double>().cross(vertices[t[2]].cast<double>())) / 6.0;
  }
  return v;
}

SurfaceMesh ExtractSurface(const std::vector<Eigen::Vector3d>& x, const std::vector<float>& hardening,
                           const SurfaceOptions& o, const Skin* skin, SurfaceFieldCache* cache,
                           const std::vector<std::uint8_t>* still) {
  SurfaceFieldCache::State* kept = cache ? cache->state.get() : nullptr;
  if (kept) {
    const SurfaceOptions& c = kept->options;
    if (kept->skin != skin || c.voxel != o.voxel || c.radius != o.radius || c.support != o.support ||
        c.skin_overlap != o.skin_overlap) {
      cache->Clear();
    }
    kept->options = o;
    kept->skin = skin;
    kept->fresh.clear();
    kept->fresh_clips.clear();
    kept->fresh_still.clear();
    kept->still_used.clear();
    kept->still_remade.clear();
    kept->evaluated = 0;
    kept->reused = kept->bricks = kept->reused_still = kept->mesh_kept = 0;
  }
  if (x.empty()) {
    if (cache) cache->Clear();
    return {};
  }
  if (still && still->size() != x.size()) {
    throw InputError("surface: " + std::to_string(still->size()) + " still marks for " + std::to_string(x.size()) +
                     " particles");
  }
  std::vector<std::uint32_t> moving_index, still_index;
  if (still) {
    for (std::uint32_t i = 0; i < x.size(); ++i) ((*still)[i] ? still_index : moving_index).push_back(i);
  }
  const CellIndex moving(x, hardening, o.support, still ? &moving_index : nullptr);
  const CellIndex stills(x, hardening, o.support, &still_index);
  // Bricks: those the support of some cell's particles reaches.
  const double brick = kBrick * o.voxel;
  std::vector<BrickKey> bricks;
  {
    std::vector<std::pair<const CellIndex*, std::pair<std::uint32_t, std::uint32_t>>> ranges;
    ranges.reserve(moving.Cells() + stills.Cells());
    for (const CellIndex* cells : {&moving, &stills}) {
      for (std::size_t c = 0; c < cells->Cells(); ++c) ranges.emplace_back(cells, std::pair{cells->starts[c], cells->starts[c + 1]});
    }
    // Each cell's box of bricks: a voxel more than the support, for the far end of an edge
    // crossing φ = 0 lies in a brick of its own, which must exist for the edge's vertex.
    std::vector<std::array<BrickKey, 2>> boxes(ranges.size());
    detail::ParallelFor("surface_bricks", ranges.size(), [&](std::size_t c) {
      const auto& [cells, range] = ranges[c];
      Eigen::Vector3f lo = cells->x[range.first], hi = lo;
      for (std::uint32_t p = range.first; p < range.second; ++p) {
        lo = lo.cwiseMin(cells->x[p]);
        hi = hi.cwiseMax(cells->x[p]);
      }
      for (int a = 0; a < 3; ++a) {
        boxes[c][0][a] = Floor((lo[a] - o.support - o.voxel) / brick);
        boxes[c][1][a] = Floor((hi[a] + o.support + o.voxel) / brick);
      }
    });
    // Marked in a grid over all the boxes and read back in key order (x, then y, then z): no
    // sort of the cells' many overlapping keys, which took a tenth of the surface's time. Where
    // the boxes are spread too thin for such a grid, sorted.
    BrickKey g0 = boxes.empty() ? BrickKey{} : boxes[0][0], g1 = boxes.empty() ? BrickKey{} : boxes[0][1];
    std::size_t listed = 0;
    for (const auto& [b0, b1] : boxes) {
      listed += static_cast<std::size_t>((b1[0] - b0[0] + 1) * (b1[1] - b0[1] + 1) * (b1[2] - b0[2] + 1));
      for (int a = 0; a < 3; ++a) {
        g0[a] = std::min(g0[a], b0[a]);
        g1[a] = std::max(g1[a], b1[a]);
      }
    }
    const std::int64_t nx = g1[0] - g0[0] + 1, ny = g1[1] - g0[1] + 1, nz = g1[2] - g0[2] + 1;
    if (!boxes.empty() && static_cast<double>(nx) * double(ny) * double(nz) <= 16.0 * double(listed) + 65536.0) {
      std::vector<std::uint8_t> marked(static_cast<std::size_t>(nx * ny * nz), 0);
      for (const auto& [b0, b1] : boxes) {
        for (std::int64_t xb = b0[0]; xb <= b1[0]; ++xb) {
          for (std::int64_t y = b0[1]; y <= b1[1]; ++y) {
            std::uint8_t* row = marked.data() + ((xb - g0[0]) * ny + (y - g0[1])) * nz;
            std::fill(row + (b0[2] - g0[2]), row + (b1[2] - g0[2]) + 1, std::uint8_t{1});
          }
        }
      }
      for (std::int64_t xb = 0; xb < nx; ++xb) {
        for (std::int64_t y = 0; y < ny; ++y) {
          const std::uint8_t* row = marked.data() + (xb * ny + y) * nz;
          for (std::int64_t z = 0; z < nz; ++z) {
            if (row[z]) bricks.push_back({g0[0] + xb, g0[1] + y, g0[2] + z});
          }
        }
      }
    } else {
      std::vector<std::uint64_t> keys;
      for (const auto& [b0, b1] : boxes) {
        for (std::int64_t z = b0[2]; z <= b1[2]; ++z) {
          for (std::int64_t y = b0[1]; y <= b1[1]; ++y) {
            for (std::int64_t xb = b0[0]; xb <= b1[0]; ++xb) keys.push_back(detail::PackKey({xb, y, z}));
          }
        }
      }
      tbb::parallel_sort(keys.begin(), keys.end());
      keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
      bricks.reserve(keys.size());
      constexpr std::int64_t kBias = 1 << 20;
      for (const std::uint64_t k : keys) {
        bricks.push_back({static_cast<std::int64_t>(k >> 42 & 0x1FFFFF) - kBias,
                          static_cast<std::int64_t>(k >> 21 & 0x1FFFFF) - kBias,
                          static_cast<std::int64_t>(k & 0x1FFFFF) - kBias});
      }
    }
  }
  SurfaceMesh mesh = detail::MarchBricks(bricks, o.voxel, ParticleField{moving, stills, o, skin, kept},
                                         kept ? &kept->march : nullptr, kept ? &kept->spare : nullptr);
  if (kept) {
    // Keep this extraction's bricks: the fresh ones replace theirs; those gone are dropped.
    kept->bricks = bricks.size();
    kept->reused = bricks.size() - kept->evaluated.load();
    kept->mesh_kept = static_cast<std::size_t>(
        std::count_if(kept->march.begin(), kept->march.end(), [](const detail::MarchBrick& m) { return m.unchanged; }));
    for (auto& [key, entry] : kept->fresh) kept->entries[key] = std::move(entry);
    kept->fresh.clear();
    for (auto& [key, clip] : kept->fresh_clips) kept->clips.emplace(key, std::move(clip));
    kept->fresh_clips.clear();
    // Still sums are kept only where moving blood is now: where it has gone, the brick's whole
    // field is reused while nothing changes, and they would only hold memory.
    kept->reused_still = kept->still_used.size();
    kept->still_used.insert(kept->still_used.end(), kept->still_remade.begin(), kept->still_remade.end());
    for (auto& [key, sums] : kept->fresh_still) {
      kept->still_used.push_back(key);
      kept->still_sums[key] = std::move(sums);
    }
    kept->fresh_still.clear();
    std::sort(kept->still_used.begin(), kept->still_used.end());
    std::erase_if(kept->still_sums, [&](const auto& e) {
      return !std::binary_search(kept->still_used.begin(), kept->still_used.end(), e.first);
    });
    std::vector<std::uint64_t> live(bricks.size());
    for (std::size_t b = 0; b < bricks.size(); ++b) {
      live[b] = detail::PackKey({bricks[b][0] * kBrick, bricks[b][1] * kBrick, bricks[b][2] * kBrick});
    }
    std::sort(live.begin(), live.end());
    std::erase_if(kept->entries, [&](const auto& e) { return !std::binary_search(live.begin(), live.end(), e.first); });
    std::erase_if(kept->clips, [&](const auto& e) { return !std::binary_search(live.begin(), live.end(), e.first); });
  }
  if (o.smoothing > 0) {
    detail::SmoothBuffers own;
    detail::Smooth(mesh, o.smoothing, kept ? kept->smooth : own);
  }
  return mesh;
}

}  // namespace bleedsim
