// Neighbour search on a uniform grid (cell = support radius): a counting sort over a dense box of
// cells where the particles are compact, else cells sorted along a Morton curve in a hash table.
#include "neighbors/hash_grid.h"

#include "core/cpu.h"
#include "core/parallel.h"

#include <bleedsim/errors.h>

#include <tbb/parallel_sort.h>

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace bleedsim::detail {
namespace {

constexpr std::uint64_t kEmpty = std::numeric_limits<std::uint64_t>::max();

// Spreads the low 21 bits of v so that two zero bits follow each bit.
std::uint64_t Spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

std::uint64_t Mix(std::uint64_t k) {
  k ^= k >> 33;
  k *= 0xff51afd7ed558ccdULL;
  k ^= k >> 33;
  return k;
}

}  // namespace

HashGrid::HashGrid(const Vec3& domain_min, const Vec3& domain_max,
                   const std::array<AxisBoundary, 3>& boundary, double h)
    : origin_(domain_min), length_(domain_max - domain_min), h_(h) {
  for (int a = 0; a < 3; ++a) {
    periodic_[a] = boundary[a] == AxisBoundary::kPeriodic;
    if (periodic_[a]) {
      const auto n = static_cast<std::int64_t>(std::floor(length_[a] / h));
      if (n < 3) {
        throw InputError("domain axis " + std::string(1, "xyz"[a]) +
                         " is periodic but shorter than three kernel radii (" +
                         std::to_string(3 * h) + " m)");
      }
      cells_[a] = n;
      cell_size_[a] = length_[a] / static_cast<double>(n);
      any_periodic_ = true;
    } else {
      cells_[a] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(length_[a] / h)));
      cell_size_[a] = h;
    }
    if (cells_[a] > (1 << 20)) {
      throw InputError("domain axis " + std::string(1, "xyz"[a]) + " spans more than 2^20 cells");
    }
  }
}

std::array<std::int64_t, 3> HashGrid::CellOf(const Eigen::Vector3d& x) const {
  std::array<std::int64_t, 3> c{};
  for (int a = 0; a < 3; ++a) {
    // Truncation is the floor wherever the clamp keeps the value (below zero it gives zero).
    auto ci = static_cast<std::int64_t>((x[a] - origin_[a]) / cell_size_[a]);
    c[a] = std::clamp<std::int64_t>(ci, 0, cells_[a] - 1);
  }
  return c;
}

std::uint64_t HashGrid::KeyOf(std::array<std::int64_t, 3> c) const {
  return Spread3(static_cast<std::uint64_t>(c[0])) |
         Spread3(static_cast<std::uint64_t>(c[1])) << 1 |
         Spread3(static_cast<std::uint64_t>(c[2])) << 2;
}

std::int64_t HashGrid::FindCell(std::uint64_t key) const {
  std::uint64_t slot = Mix(key) & table_mask_;
  while (true) {
    const Slot& s = table_[slot];
    if (s.key == key) return static_cast<std::int64_t>(slot);
    if (s.key == kEmpty) return -1;
    slot = (slot + 1) & table_mask_;
  }
}

void HashGrid::Build(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive) {
  if (!passive.empty() && passive.size() != x.size()) {
    throw InputError("the passive marks (" + std::to_string(passive.size()) + ") do not match the " +
                     std::to_string(x.size()) + " particles");
  }
  if (!any_periodic_ && BuildDense(x, passive)) {
    path_ = rows_full_ ? Path::kDense : Path::kDenseRows;
    return;
  }
  path_ = Path::kHash;
  Sort(x);
  Gather(x, passive);
}

void HashGrid::Sort(const std::vector<Eigen::Vector3d>& x) {
  const std::size_t n = x.size();
  // Sort particle indices by the Morton key of their cell (ties by index, so it is stable).
  keys_.resize(n);
  ParallelFor("grid_keys", n, [&](std::size_t i) { keys_[i] = KeyOf(CellOf(x[i])); });
  if (order_.size() != n) {
    order_.resize(n);
    for (std::size_t k = 0; k < n; ++k) order_[k] = static_cast<std::uint32_t>(k);
  }
  tbb::parallel_sort(order_.begin(), order_.end(), [this](std::uint32_t a, std::uint32_t b) {
    return keys_[a] < keys_[b] || (keys_[a] == keys_[b] && a < b);
  });
  auto key_at = [this](std::size_t k) { return keys_[order_[k]]; };

  // Index the occupied cells in an open-addressing table.
  std::size_t occupied = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (k == 0 || key_at(k) != key_at(k - 1)) ++occupied;
  }
  std::size_t capacity = 16;
  while (capacity < 2 * occupied) capacity <<= 1;
  table_.assign(capacity, Slot{kEmpty, 0, 0});
  table_mask_ = capacity - 1;
  for (std::size_t k = 0; k < n;) {
    std::size_t e = k + 1;
    while (e < n && key_at(e) == key_at(k)) ++e;
    std::uint64_t slot = Mix(key_at(k)) & table_mask_;
    while (table_[slot].key != kEmpty) slot = (slot + 1) & table_mask_;
    table_[slot] = {key_at(k), static_cast<std::uint32_t>(k), static_cast<std::uint32_t>(e)};
    k = e;
  }
}

namespace {

// Appends to `out` the candidates [lo, hi) of sorted positions (sx, sy, sz) within h of xi, as
// the particle indices order[k], skipping particle `self`. Two passes: distances into
// `d2` (vectorised), then a branch-free compaction, since most candidates fail, unpredictably.
template <bool kPeriodic>
std::uint32_t FilterRange(const float* __restrict sx, const float* __restrict sy, const float* __restrict sz,
                          const std::uint32_t* __restrict order, std::uint32_t lo, std::uint32_t hi,
                          const Eigen::Vector3f& xi, float h2, std::uint32_t self, const bool* periodic,
                          const Eigen::Vector3f& length, float* __restrict d2, std::uint32_t* __restrict out) {
  const std::size_t m = hi - lo;
  sx += lo;
  sy += lo;
  sz += lo;
  order += lo;
  const float px = xi.x(), py = xi.y(), pz = xi.z();
  for (std::size_t k = 0; k < m; ++k) {
    float dx = px - sx[k], dy = py - sy[k], dz = pz - sz[k];
    if constexpr (kPeriodic) {
      if (periodic[0]) dx -= length.x() * std::round(dx / length.x());
      if (periodic[1]) dy -= length.y() * std::round(dy / length.y());
      if (periodic[2]) dz -= length.z() * std::round(dz / length.z());
    }
    d2[k] = dx * dx + dy * dy + dz * dz;
  }
  std::uint32_t cnt = 0;
  for (std::size_t k = 0; k < m; ++k) {
    out[cnt] = order[k];
    cnt += static_cast<std::uint32_t>((d2[k] < h2) & (order[k] != self));
  }
  return cnt;
}

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// For each 8-bit mask, the set lanes first: the permutation that packs them to the left.
struct LeftPack {
  std::array<std::array<std::int32_t, 8>, 256> lanes{};
  constexpr LeftPack() {
    for (int m = 0; m < 256; ++m) {
      int k = 0;
      for (int b = 0; b < 8; ++b) {
        if (m & (1 << b)) lanes[m][k++] = b;
      }
    }
  }
};
constexpr LeftPack kLeftPack;

// FilterRange on open axes with AVX2, eight candidates at a time: the distances' mask selects a
// permutation that packs the accepted indices to the left, stored whole (`out` has 8 of slack).
__attribute__((target("avx2,popcnt"))) std::uint32_t FilterRangeAvx2(
    const float* __restrict sx, const float* __restrict sy, const float* __restrict sz,
    const std::uint32_t* __restrict order, std::uint32_t lo, std::uint32_t hi, const Eigen::Vector3f& xi,
    float h2, std::uint32_t self, std::uint32_t* __restrict out) {
  const std::size_t m = hi - lo;
  sx += lo;
  sy += lo;
  sz += lo;
  order += lo;
  const __m256i me = _mm256_set1_epi32(static_cast<int>(self));
  const __m256 px = _mm256_set1_ps(xi.x()), py = _mm256_set1_ps(xi.y()), pz = _mm256_set1_ps(xi.z());
  const __m256 radius2 = _mm256_set1_ps(h2);
  std::uint32_t cnt = 0;
  std::size_t k = 0;
  for (; k + 8 <= m; k += 8) {
    const __m256 dx = _mm256_sub_ps(px, _mm256_loadu_ps(sx + k));
    const __m256 dy = _mm256_sub_ps(py, _mm256_loadu_ps(sy + k));
    const __m256 dz = _mm256_sub_ps(pz, _mm256_loadu_ps(sz + k));
    const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
    const __m256i idx = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(order + k));
    const __m256 near = _mm256_cmp_ps(d2, radius2, _CMP_LT_OQ);
    const __m256 other = _mm256_castsi256_ps(_mm256_xor_si256(_mm256_cmpeq_epi32(idx, me), _mm256_set1_epi32(-1)));
    const auto mask = static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(near, other)));
    const __m256i perm = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLeftPack.lanes[mask].data()));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + cnt), _mm256_permutevar8x32_epi32(idx, perm));
    cnt += static_cast<std::uint32_t>(__builtin_popcount(mask));
  }
  if (k < m) {
    // The last one to seven candidates, the lanes past them masked off (their loads too).
    const __m256i lanes = _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m - k)),
                                             _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    const __m256 dx = _mm256_sub_ps(px, _mm256_maskload_ps(sx + k, lanes));
    const __m256 dy = _mm256_sub_ps(py, _mm256_maskload_ps(sy + k, lanes));
    const __m256 dz = _mm256_sub_ps(pz, _mm256_maskload_ps(sz + k, lanes));
    const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
    const __m256i idx = _mm256_maskload_epi32(reinterpret_cast<const int*>(order + k), lanes);
    const __m256 near = _mm256_and_ps(_mm256_cmp_ps(d2, radius2, _CMP_LT_OQ), _mm256_castsi256_ps(lanes));
    const __m256 other = _mm256_castsi256_ps(_mm256_xor_si256(_mm256_cmpeq_epi32(idx, me), _mm256_set1_epi32(-1)));
    const auto mask = static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(near, other)));
    const __m256i perm = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLeftPack.lanes[mask].data()));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + cnt), _mm256_permutevar8x32_epi32(idx, perm));
    cnt += static_cast<std::uint32_t>(__builtin_popcount(mask));
  }
  return cnt;
}
#endif

}  // namespace

void HashGrid::Gather(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive) {
  FillLists(
      x, passive, [&](std::size_t i) { return CellOf(x[i]); },
      [this](const std::array<std::int64_t, 3>& c, std::array<std::array<std::uint32_t, 2>, 27>& ranges) {
        return NeighborRanges(c, ranges);
      });
}

template <class CellFn, class RangesFn>
void HashGrid::FillLists(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive,
                         CellFn&& cell_of, RangesFn&& ranges_of) {
  const std::size_t n = x.size();
  // A passive particle (congealed scab) gets no list: the active ones find it among theirs.
  const bool any_passive = !passive.empty();
  // Candidates stream from a copy of the positions in cell order, one array per axis.
  sx_.resize(n);
  sy_.resize(n);
  sz_.resize(n);
  ParallelFor("grid_copy", n, [&](std::size_t k) {
    const Eigen::Vector3d& p = x[order_[k]];
    sx_[k] = static_cast<float>(p.x());
    sy_[k] = static_cast<float>(p.y());
    sz_[k] = static_cast<float>(p.z());
  });
  // Gather neighbour lists block by block; each block owns its storage, reused across builds.
  const std::size_t nblocks = (n + (1u << kBlockShift) - 1) >> kBlockShift;
  narrow_ = n <= 65536;
  blocks16_.resize(narrow_ ? nblocks : 0);
  blocks32_.resize(narrow_ ? 0 : nblocks);
  begin_.resize(n);
  count_.resize(n);
  const auto h2 = static_cast<float>(h_ * h_);
  const Eigen::Vector3f length = length_.cast<float>();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const bool avx2 = vector_filter_ && !any_periodic_ && CpuHasAvx2();
#else
  constexpr bool avx2 = false;
#endif
  ParallelForChunks("grid_neighbors", nblocks, 1, [&](std::size_t b0, std::size_t b1) {
    // Consecutive particles mostly share a cell (the store is kept in Morton order), so the
    // neighbour-cell ranges are found once per run of particles in the same cell.
    std::array<std::int64_t, 3> last_cell{-1, -1, -1};
    std::array<std::array<std::uint32_t, 2>, 27> ranges{};
    int nranges = 0;
    std::vector<std::uint32_t> scratch;
    std::vector<float> d2;
    std::vector<std::uint32_t> list;
    for (std::size_t b = b0; b < b1; ++b) {
      list.clear();
      const std::size_t lo = b << kBlockShift;
      const std::size_t hi = std::min(n, lo + (std::size_t{1} << kBlockShift));
      for (std::size_t i = lo; i < hi; ++i) {
        begin_[i] = static_cast<std::uint32_t>(list.size());
        if (any_passive && passive[i]) {
          count_[i] = 0;
          continue;
        }
        const std::array<std::int64_t, 3> c = cell_of(i);
        if (c != last_cell) {
          last_cell = c;
          nranges = ranges_of(c, ranges);
          std::size_t total = 0, longest = 0;
          for (int r = 0; r < nranges; ++r) {
            total += ranges[r][1] - ranges[r][0];
            longest = std::max<std::size_t>(longest, ranges[r][1] - ranges[r][0]);
          }
          if (scratch.size() < total + 8) scratch.resize(total + 8);
          if (d2.size() < longest) d2.resize(longest);
        }
        const Eigen::Vector3f xi = x[i].cast<float>();
        std::uint32_t cnt = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
        if (avx2) {
          for (int r = 0; r < nranges; ++r) {
            cnt += FilterRangeAvx2(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges[r][0], ranges[r][1],
                                   xi, h2, static_cast<std::uint32_t>(i), scratch.data() + cnt);
          }
        }
#endif
        for (int r = 0; r < nranges && !avx2; ++r) {
          cnt += any_periodic_
                     ? FilterRange<true>(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges[r][0],
                                         ranges[r][1], xi, h2, static_cast<std::uint32_t>(i), periodic_.data(), length,
                                         d2.data(), scratch.data() + cnt)
                     : FilterRange<false>(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges[r][0],
                                          ranges[r][1], xi, h2, static_cast<std::uint32_t>(i), periodic_.data(), length,
                                          d2.data(), scratch.data() + cnt);
        }
        list.insert(list.end(), scratch.begin(), scratch.begin() + cnt);
        if (cnt > std::numeric_limits<std::uint16_t>::max()) {
          throw InputError("particle " + std::to_string(i) + " has " + std::to_string(cnt) +
                           " neighbours: the fluid is compressed beyond recovery");
        }
        count_[i] = static_cast<std::uint16_t>(cnt);
      }
      // Copy into the block's own storage, which then grows only to what it needs.
      if (narrow_) blocks16_[b].assign(list.begin(), list.end());
      else blocks32_[b].assign(list.begin(), list.end());
    }
  });
}

bool HashGrid::BuildDense(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive) {
  const std::size_t n = x.size();
  if (n == 0) return false;
  // Cells of h across y and z, and kDenseSplit narrower columns along x: a particle's candidates
  // are then the 9 rows around its cell, each cut to the (2·kDenseSplit + 1) columns that reach
  // within h of it, 2.25 h of row instead of 3 h. The particles' box in those cells; too sparse
  // a box goes to the hash table instead.
  const double column = cell_size_[0] / kDenseSplit;
  const auto max_column = cells_[0] * kDenseSplit - 1;
  auto column_of = [&](double px) {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((px - origin_[0]) / column)), 0, max_column);
  };
  auto cell_of = [&](const Eigen::Vector3d& p) {
    auto c = CellOf(p);
    c[0] = column_of(p.x());
    return c;
  };
  // The box of the particles with lists: a passive one (scab) outside it, by more than the
  // candidates' reach, is no one's neighbour and stays out of the cells.
  const bool any_passive = !passive.empty();
  using Box = std::array<std::int64_t, 6>;
  const Box none{std::numeric_limits<std::int64_t>::max(), std::numeric_limits<std::int64_t>::max(),
                 std::numeric_limits<std::int64_t>::max(), -1, -1, -1};
  Box box = ParallelReduce(
      "grid_box", n, none,
      [&](std::size_t i) {
        if (any_passive && passive[i]) return none;
        const auto c = cell_of(x[i]);
        return Box{c[0], c[1], c[2], c[0], c[1], c[2]};
      },
      [](Box a, const Box& b) {
        for (int k = 0; k < 3; ++k) a[k] = std::min(a[k], b[k]);
        for (int k = 3; k < 6; ++k) a[k] = std::max(a[k], b[k]);
        return a;
      });
  if (box[3] < 0) box = {0, 0, 0, 0, 0, 0};  // all passive: no lists, one cell
  if (any_passive) {
    // Grown by the reach of the candidates' columns (one cell and a column of rounding) and rows.
    const std::int64_t reach[3] = {kDenseSplit + 1, 1, 1};
    const std::int64_t top[3] = {max_column, cells_[1] - 1, cells_[2] - 1};
    for (int a = 0; a < 3; ++a) {
      box[a] = std::max<std::int64_t>(box[a] - reach[a], 0);
      box[a + 3] = std::min<std::int64_t>(box[a + 3] + reach[a], top[a]);
    }
  }
  for (int a = 0; a < 3; ++a) {
    box_min_[a] = box[a];
    box_cells_[a] = box[a + 3] - box[a] + 1;
  }
  // Rows of cells along x by (y, z); each keeps only the columns from its first occupied one to
  // its last, so that a film on an arm with drops far below costs its rows, not its whole box.
  const std::size_t rows = static_cast<std::size_t>(box_cells_[1] * box_cells_[2]);
  if (rows > 16 * n && rows > (std::size_t{1} << 16)) return false;
  // Each particle's row and column in the box, or none outside it.
  constexpr std::uint64_t kOutside = ~std::uint64_t{0};
  keys_.resize(n);
  const std::size_t inside_box = ParallelReduce(
      "grid_dense_keys", n, std::size_t{0},
      [&](std::size_t i) {
        const auto c = cell_of(x[i]);
        bool inside = true;
        for (int a = 0; a < 3; ++a) inside &= c[a] >= box_min_[a] && c[a] < box_min_[a] + box_cells_[a];
        keys_[i] = inside ? static_cast<std::uint64_t>((c[1] - box_min_[1]) + box_cells_[1] * (c[2] - box_min_[2]))
                                    << 32 |
                                static_cast<std::uint64_t>(c[0] - box_min_[0])
                          : kOutside;
        return std::size_t{inside};
      },
      [](std::size_t a, std::size_t b) { return a + b; });
  // Where the box is full (a block of fluid: at most two of its columns, kDenseSplit to a cell, a
  // particle), every row spans it; else each row is cut to its occupied columns. Every column
  // costs two passes a build: blood on an arm spans a box of 200,000 with its rows cut to 3,600.
  const std::size_t width = static_cast<std::size_t>(box_cells_[0]);
  const bool full = width * rows <= 2 * inside_box;
  rows_full_ = full;
  row_lo_.assign(rows, full ? 0 : std::numeric_limits<std::int32_t>::max());
  row_hi_.assign(rows, full ? static_cast<std::int32_t>(width - 1) : -1);
  if (!full) {
    for (std::size_t i = 0; i < n; ++i) {
      if (keys_[i] == kOutside) continue;
      const std::size_t row = keys_[i] >> 32;
      const auto col = static_cast<std::int32_t>(keys_[i] & 0xFFFFFFFFu);
      row_lo_[row] = std::min(row_lo_[row], col);
      row_hi_[row] = std::max(row_hi_[row], col);
    }
  }
  row_offset_.resize(rows);
  std::size_t cells = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    row_offset_[r] = static_cast<std::uint32_t>(cells);
    if (row_hi_[r] >= row_lo_[r]) cells += static_cast<std::size_t>(row_hi_[r] - row_lo_[r] + 1);
  }
  // The array costs two passes over every cell each build and 4 bytes a cell: keep it within a
  // few cells a particle, or within a megabyte where the particles are sparse but few. Even
  // there the passes cost less than sorting into the hash table and looking up 27 cells a cell.
  if (cells > kDenseSplit * 8 * n && (cells > kDenseSplit * 64 * n || cells > (std::size_t{1} << 18))) return false;
  // Counting sort by the cell, x fastest in a row, so that a row's columns are one range.
  // Stable, so the order is deterministic. Particles outside the box go to one more cell past
  // the end, which no range reads.
  ParallelFor("grid_dense_cells", n, [&](std::size_t i) {
    if (keys_[i] == kOutside) {
      keys_[i] = cells;
      return;
    }
    const std::size_t row = keys_[i] >> 32;
    keys_[i] = row_offset_[row] + ((keys_[i] & 0xFFFFFFFFu) - static_cast<std::uint64_t>(row_lo_[row]));
  });
  // Counts, their running sums as each cell's end, then the particles placed from the last
  // with the ends as cursors, which leaves each at its cell's start (two passes over the cells).
  cell_start_.assign(cells + 2, 0);
  for (std::size_t i = 0; i < n; ++i) ++cell_start_[keys_[i]];
  for (std::size_t c = 0; c <= cells; ++c) cell_start_[c + 1] += cell_start_[c];
  order_.resize(n);
  for (std::size_t i = n; i-- > 0;) order_[--cell_start_[keys_[i]]] = static_cast<std::uint32_t>(i);
  table_.clear();  // the hash table is stale; FindCell is not used on this path
  // Keyed by the first column within reach (x − h), which fixes the last (x + h) as well.
  FillLists(
      x, passive,
      [&](std::size_t i) {
        const auto c = CellOf(x[i]);
        return std::array<std::int64_t, 3>{column_of(x[i].x() - h_), c[1], c[2]};
      },
      [this](const std::array<std::int64_t, 3>& c, std::array<std::array<std::uint32_t, 2>, 27>& ranges) {
        const std::int64_t cy = c[1] - box_min_[1], cz = c[2] - box_min_[2];
        const std::int64_t x0 = std::max<std::int64_t>(c[0] - box_min_[0], 0);
        const std::int64_t x1 = std::min<std::int64_t>(c[0] + 2 * kDenseSplit - box_min_[0], box_cells_[0] - 1);
        const std::int64_t y1 = std::min(cy + 1, box_cells_[1] - 1), z1 = std::min(cz + 1, box_cells_[2] - 1);
        int nranges = 0;
        if (x1 < x0) return 0;
        for (std::int64_t z = std::max<std::int64_t>(cz - 1, 0); z <= z1; ++z) {
          for (std::int64_t y = std::max<std::int64_t>(cy - 1, 0); y <= y1; ++y) {
            const auto row = static_cast<std::size_t>(y + box_cells_[1] * z);
            std::uint32_t b, e;
            if (rows_full_) {
              const std::size_t at = row * static_cast<std::size_t>(box_cells_[0]);
              b = cell_start_[at + x0];
              e = cell_start_[at + x1 + 1];
            } else {
              const std::int64_t lo = std::max<std::int64_t>(x0, row_lo_[row]);
              const std::int64_t hi = std::min<std::int64_t>(x1, row_hi_[row]);
              if (hi < lo) continue;  // also an empty row
              const std::size_t at = row_offset_[row];
              b = cell_start_[at + static_cast<std::size_t>(lo - row_lo_[row])];
              e = cell_start_[at + static_cast<std::size_t>(hi - row_lo_[row]) + 1];
            }
            if (e > b) ranges[nranges++] = {b, e};
          }
        }
        return nranges;
      });
  return true;
}

int HashGrid::NeighborRanges(const std::array<std::int64_t, 3>& c,
                             std::array<std::array<std::uint32_t, 2>, 27>& ranges) const {
  // The Morton key is the OR of each axis's spread bits: spread each neighbouring coordinate once.
  std::array<std::array<std::uint64_t, 3>, 3> spread{};
  std::array<std::array<bool, 3>, 3> valid{};
  for (int a = 0; a < 3; ++a) {
    for (int d = -1; d <= 1; ++d) {
      std::int64_t cc = c[a] + d;
      valid[a][d + 1] = true;
      if (cc < 0 || cc >= cells_[a]) {
        if (periodic_[a]) cc = (cc + cells_[a]) % cells_[a];
        else valid[a][d + 1] = false;
      }
      spread[a][d + 1] = Spread3(static_cast<std::uint64_t>(std::max<std::int64_t>(cc, 0))) << a;
    }
  }
  int nranges = 0;
  std::array<std::int64_t, 27> seen{};
  for (int dz = 0; dz < 3; ++dz) {
    if (!valid[2][dz]) continue;
    for (int dy = 0; dy < 3; ++dy) {
      if (!valid[1][dy]) continue;
      for (int dx = 0; dx < 3; ++dx) {
        if (!valid[0][dx]) continue;
        const std::int64_t slot = FindCell(spread[0][dx] | spread[1][dy] | spread[2][dz]);
        if (slot < 0) continue;
        // A periodic axis of three cells wraps onto the same cell twice.
        if (std::find(seen.begin(), seen.begin() + nranges, slot) != seen.begin() + nranges) continue;
        seen[nranges] = slot;
        ranges[nranges++] = {table_[slot].begin, table_[slot].end};
      }
    }
  }
  // Cells adjacent in the order read as one range.
  std::sort(ranges.begin(), ranges.begin() + nranges);
  int merged = 0;
  for (int r = 0; r < nranges; ++r) {
    if (merged > 0 && ranges[merged - 1][1] == ranges[r][0]) ranges[merged - 1][1] = ranges[r][1];
    else ranges[merged++] = ranges[r];
  }
  return merged;
}

std::size_t HashGrid::Bytes() const {
  std::size_t bytes = keys_.capacity() * 8 + (sx_.capacity() + sy_.capacity() + sz_.capacity()) * 4 +
                      order_.capacity() * 4 +
                      table_.capacity() * sizeof(Slot) + begin_.capacity() * 4 +
                      count_.capacity() * 2 + cell_start_.capacity() * 4 +
                      (row_lo_.capacity() + row_hi_.capacity() + row_offset_.capacity()) * 4;
  for (const auto& b : blocks16_) bytes += b.capacity() * 2;
  for (const auto& b : blocks32_) bytes += b.capacity() * 4;
  return bytes;
}

std::size_t HashGrid::PairCount() const {
  std::size_t pairs = 0;
  for (auto c : count_) pairs += c;
  return pairs;
}

}  // namespace bleedsim::detail
