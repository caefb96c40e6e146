// Neighbour search on a uniform grid (cell = support radius): a counting sort over a dense box of
// cells where the particles are compact, else cells sorted along a Morton curve in a hash table.
#include "neighbors/hash_grid.h"

#include "core/cpu.h"
#include "core/left_pack.h"
#include "core/parallel.h"

#include <bleedsim/errors.h>

#include <tbb/parallel_sort.h>

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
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

// The lanes of one particle's filter: its position, h², its index.
struct FilterLanes {
  __m256 px, py, pz, radius2;
  __m256i me;
};

// Eight candidates of FilterRangesAvx2 (`live` marks those there are): the distances' mask
// selects a permutation that packs the accepted indices to the left, stored whole at out + cnt.
__attribute__((target("avx2,popcnt"))) inline void FilterEight(const FilterLanes& p, __m256 x, __m256 y, __m256 z,
                                                               __m256i idx, __m256 live, std::uint32_t* out,
                                                               std::uint32_t& cnt) {
  const __m256 dx = _mm256_sub_ps(p.px, x), dy = _mm256_sub_ps(p.py, y), dz = _mm256_sub_ps(p.pz, z);
  const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)), _mm256_mul_ps(dz, dz));
  const __m256 near = _mm256_and_ps(_mm256_cmp_ps(d2, p.radius2, _CMP_LT_OQ), live);
  const __m256 other = _mm256_castsi256_ps(_mm256_xor_si256(_mm256_cmpeq_epi32(idx, p.me), _mm256_set1_epi32(-1)));
  const auto mask = static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(near, other)));
  const __m256i perm = LeftPackLanes(mask);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + cnt), _mm256_permutevar8x32_epi32(idx, perm));
  cnt += static_cast<std::uint32_t>(__builtin_popcount(mask));
}

// FilterRange on open axes with AVX2 over each of a particle's candidate ranges, eight
// candidates at a time (`out` has 8 of slack). One call takes all the ranges: the particle's
// lanes are set up once.
__attribute__((target("avx2,popcnt"))) std::uint32_t FilterRangesAvx2(
    const float* __restrict sx, const float* __restrict sy, const float* __restrict sz,
    const std::uint32_t* __restrict order, const std::array<std::uint32_t, 2>* ranges, int nranges,
    const Eigen::Vector3f& xi, float h2, std::uint32_t self, std::uint32_t* __restrict out) {
  const FilterLanes p{_mm256_set1_ps(xi.x()), _mm256_set1_ps(xi.y()), _mm256_set1_ps(xi.z()), _mm256_set1_ps(h2),
                      _mm256_set1_epi32(static_cast<int>(self))};
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  std::uint32_t cnt = 0;
  const __m256 all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  for (int r = 0; r < nranges; ++r) {
    const std::size_t lo = ranges[r][0], m = ranges[r][1] - lo;
    const float *x = sx + lo, *y = sy + lo, *z = sz + lo;
    const std::uint32_t* const o = order + lo;
    std::size_t k = 0;
    for (; k + 8 <= m; k += 8) {
      FilterEight(p, _mm256_loadu_ps(x + k), _mm256_loadu_ps(y + k), _mm256_loadu_ps(z + k),
                  _mm256_loadu_si256(reinterpret_cast<const __m256i*>(o + k)), all, out, cnt);
    }
    if (k < m) {
      // The last one to seven candidates, the lanes past them masked off (their loads too).
      const __m256i lanes = _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m - k)), lane);
      FilterEight(p, _mm256_maskload_ps(x + k, lanes), _mm256_maskload_ps(y + k, lanes),
                  _mm256_maskload_ps(z + k, lanes), _mm256_maskload_epi32(reinterpret_cast<const int*>(o + k), lanes),
                  _mm256_castsi256_ps(lanes), out, cnt);
    }
  }
  return cnt;
}
#endif

}  // namespace

void HashGrid::Gather(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive) {
  FillLists(x, passive, x.size(), false);
}

void HashGrid::CopySorted(const std::vector<Eigen::Vector3d>& x, std::size_t sorted) {
  // Candidates stream from a copy of the positions in cell order, one array per axis (the first
  // `sorted` places, those the ranges can reach).
  sx_.resize(sorted);
  sy_.resize(sorted);
  sz_.resize(sorted);
  ParallelFor("grid_copy", sorted, [&](std::size_t k) {
    const Eigen::Vector3d& p = x[order_[k]];
    sx_[k] = static_cast<float>(p.x());
    sy_[k] = static_cast<float>(p.y());
    sz_[k] = static_cast<float>(p.z());
  });
}

void HashGrid::FillLists(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive,
                         std::size_t sorted, bool dense) {
  const std::size_t n = x.size();
  // A passive particle (congealed scab) gets no list: the active ones find it among theirs.
  const bool any_passive = !passive.empty();
  CopySorted(x, sorted);
  // Settled scab's cells, kept from an earlier build (on the dense path only, keyed alike).
  const HashGrid* settled = settled_count_ > 0 ? settled_.get() : nullptr;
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
    std::array<std::array<std::uint32_t, 2>, 27> ranges{}, settled_ranges{};
    int nranges = 0, nsettled = 0;
    DenseRows rows, settled_rows;
    std::vector<float> d2;
    // The block's lists, `used` entries of it: each particle's filter writes straight to its end
    // (with 8 entries of slack for the vector filter's whole stores), sized once the ranges and
    // with them the most candidates are known.
    std::unique_ptr<std::uint32_t[]> list;  // (left uninitialised: each entry is written before read)
    std::size_t capacity = 0, used = 0, total = 0;
    for (std::size_t b = b0; b < b1; ++b) {
      used = 0;
      const std::size_t lo = b << kBlockShift;
      const std::size_t hi = std::min(n, lo + (std::size_t{1} << kBlockShift));
      for (std::size_t i = lo; i < hi; ++i) {
        begin_[i] = static_cast<std::uint32_t>(used);
        if (any_passive && passive[i]) {
          count_[i] = 0;
          continue;
        }
        // Keyed, on the dense path, by the first column within reach (x − h), which fixes the
        // last (x + h) as well.
        const std::array<std::int64_t, 3> c =
            dense ? std::array<std::int64_t, 3>{dense_cell_[i][3], dense_cell_[i][1], dense_cell_[i][2]} : CellOf(x[i]);
        if (c != last_cell) {
          last_cell = c;
          nranges = dense ? DenseRanges(c, ranges, rows) : NeighborRanges(c, ranges);
          nsettled = settled ? settled->DenseRanges(c, settled_ranges, settled_rows) : 0;
          std::size_t longest = 0;
          total = 0;
          for (int r = 0; r < nranges; ++r) {
            total += ranges[r][1] - ranges[r][0];
            longest = std::max<std::size_t>(longest, ranges[r][1] - ranges[r][0]);
          }
          for (int r = 0; r < nsettled; ++r) {
            total += settled_ranges[r][1] - settled_ranges[r][0];
            longest = std::max<std::size_t>(longest, settled_ranges[r][1] - settled_ranges[r][0]);
          }
          if (d2.size() < longest) d2.resize(longest);
        }
        if (capacity < used + total + 8) {
          const std::size_t grown = std::max(2 * capacity, used + total + 8);
          auto bigger = std::make_unique_for_overwrite<std::uint32_t[]>(grown);
          std::copy(list.get(), list.get() + used, bigger.get());
          list = std::move(bigger);
          capacity = grown;
        }
        std::uint32_t* const out = list.get() + used;
        const Eigen::Vector3f xi = x[i].cast<float>();
        std::uint32_t cnt = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
        if (avx2) {
          cnt = FilterRangesAvx2(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges.data(), nranges, xi, h2,
                                 static_cast<std::uint32_t>(i), out);
          if (nsettled > 0) {
            cnt += FilterRangesAvx2(settled->sx_.data(), settled->sy_.data(), settled->sz_.data(),
                                    settled->order_.data(), settled_ranges.data(), nsettled, xi, h2,
                                    static_cast<std::uint32_t>(i), out + cnt);
          }
        }
#endif
        for (int r = 0; r < nranges && !avx2; ++r) {
          cnt += any_periodic_
                     ? FilterRange<true>(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges[r][0],
                                         ranges[r][1], xi, h2, static_cast<std::uint32_t>(i), periodic_.data(), length,
                                         d2.data(), out + cnt)
                     : FilterRange<false>(sx_.data(), sy_.data(), sz_.data(), order_.data(), ranges[r][0],
                                          ranges[r][1], xi, h2, static_cast<std::uint32_t>(i), periodic_.data(), length,
                                          d2.data(), out + cnt);
        }
        for (int r = 0; r < nsettled && !avx2; ++r) {  // (no periodic axis where scab is kept)
          cnt += FilterRange<false>(settled->sx_.data(), settled->sy_.data(), settled->sz_.data(),
                                    settled->order_.data(), settled_ranges[r][0], settled_ranges[r][1], xi, h2,
                                    static_cast<std::uint32_t>(i), periodic_.data(), length, d2.data(),
                                    out + cnt);
        }
        used += cnt;
        if (cnt > std::numeric_limits<std::uint16_t>::max()) {
          throw InputError("particle " + std::to_string(i) + " has " + std::to_string(cnt) +
                           " neighbours: the fluid is compressed beyond recovery");
        }
        count_[i] = static_cast<std::uint16_t>(cnt);
      }
      // Copy into the block's own storage, which then grows only to what it needs.
      if (narrow_) blocks16_[b].assign(list.get(), list.get() + used);
      else blocks32_[b].assign(list.get(), list.get() + used);
    }
  });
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
                      (row_lo_.capacity() + row_hi_.capacity() + row_offset_.capacity()) * 4 +
                      dense_cell_.capacity() * sizeof(dense_cell_[0]) + settled_x_.capacity() * sizeof(settled_x_[0]);
  if (settled_) bytes += settled_->Bytes();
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
