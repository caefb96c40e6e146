// Neighbour search on a uniform grid (cell = support radius) with cells sorted along a Morton curve.
#include "neighbors/hash_grid.h"

#include "core/parallel.h"

#include <bleedsim/errors.h>

#include <tbb/parallel_sort.h>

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
    auto ci = static_cast<std::int64_t>(std::floor((x[a] - origin_[a]) / cell_size_[a]));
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

void HashGrid::Build(const std::vector<Eigen::Vector3d>& x) {
  Sort(x);
  Gather(x);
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

void HashGrid::Gather(const std::vector<Eigen::Vector3d>& x) {
  const std::size_t n = x.size();
  // Candidates stream from a copy of the positions in cell order.
  sorted_x_.resize(n);
  ParallelFor("grid_copy", n, [&](std::size_t k) { sorted_x_[k] = x[order_[k]].cast<float>(); });
  // Gather neighbour lists block by block; each block owns its storage, reused across builds.
  const std::size_t nblocks = (n + (1u << kBlockShift) - 1) >> kBlockShift;
  narrow_ = n <= 65536;
  blocks16_.resize(narrow_ ? nblocks : 0);
  blocks32_.resize(narrow_ ? 0 : nblocks);
  begin_.resize(n);
  count_.resize(n);
  const auto h2 = static_cast<float>(h_ * h_);
  const Eigen::Vector3f length = length_.cast<float>();
  ParallelForChunks("grid_neighbors", nblocks, 1, [&](std::size_t b0, std::size_t b1) {
    // Consecutive particles mostly share a cell (the store is kept in Morton order), so the 27
    // neighbour-cell ranges are looked up once per run of particles in the same cell.
    std::array<std::int64_t, 3> last_cell{-1, -1, -1};
    std::array<std::array<std::uint32_t, 2>, 27> ranges{};
    int nranges = 0;
    std::uint32_t candidates = 0;
    std::vector<std::uint32_t> scratch;
    std::vector<std::uint32_t> list;
    for (std::size_t b = b0; b < b1; ++b) {
      list.clear();
      const std::size_t lo = b << kBlockShift;
      const std::size_t hi = std::min(n, lo + (std::size_t{1} << kBlockShift));
      for (std::size_t i = lo; i < hi; ++i) {
        begin_[i] = static_cast<std::uint32_t>(list.size());
        const auto c = CellOf(x[i]);
        if (c != last_cell) {
          last_cell = c;
          nranges = 0;
          std::array<std::int64_t, 27> seen{};
          for (int dz = -1; dz <= 1; ++dz) {
            for (int dy = -1; dy <= 1; ++dy) {
              for (int dx = -1; dx <= 1; ++dx) {
                std::array<std::int64_t, 3> cc{c[0] + dx, c[1] + dy, c[2] + dz};
                bool outside = false;
                for (int a = 0; a < 3; ++a) {
                  if (cc[a] < 0 || cc[a] >= cells_[a]) {
                    if (periodic_[a]) cc[a] = (cc[a] + cells_[a]) % cells_[a];
                    else outside = true;
                  }
                }
                if (outside) continue;
                const std::int64_t slot = FindCell(KeyOf(cc));
                if (slot < 0) continue;
                if (std::find(seen.begin(), seen.begin() + nranges, slot) != seen.begin() + nranges) {
                  continue;
                }
                seen[nranges] = slot;
                ranges[nranges++] = {table_[slot].begin, table_[slot].end};
                candidates += table_[slot].end - table_[slot].begin;
              }
            }
          }
          if (scratch.size() < candidates) scratch.resize(candidates);
          candidates = 0;
        }
        // Branch-free filter: most candidates fail the distance test, unpredictably.
        const Eigen::Vector3f xi = x[i].cast<float>();
        std::uint32_t cnt = 0;
        const auto self = static_cast<std::uint32_t>(i);
        for (int r = 0; r < nranges; ++r) {
          for (std::uint32_t k = ranges[r][0]; k < ranges[r][1]; ++k) {
            Eigen::Vector3f d = xi - sorted_x_[k];
            if (any_periodic_) {
              for (int a = 0; a < 3; ++a) {
                if (periodic_[a]) d[a] -= length[a] * std::round(d[a] / length[a]);
              }
            }
            const std::uint32_t j = order_[k];
            scratch[cnt] = j;
            cnt += static_cast<std::uint32_t>((d.squaredNorm() < h2) & (j != self));
          }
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

std::size_t HashGrid::Bytes() const {
  std::size_t bytes = keys_.capacity() * 8 + sorted_x_.capacity() * 12 + order_.capacity() * 4 +
                      table_.capacity() * sizeof(Slot) + begin_.capacity() * 4 +
                      count_.capacity() * 2;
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
