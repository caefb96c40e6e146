// The neighbour grid's dense path: a counting sort over a dense box of cells where the particles
// are compact, and the cells of settled scab kept from one build to the next.
#include "neighbors/hash_grid.h"

#include "core/parallel.h"

#include <bleedsim/errors.h>

#include <algorithm>
#include <limits>
#include <string>

namespace bleedsim::detail {

void HashGrid::Build(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive,
                     std::size_t settled_count) {
  if (!passive.empty() && passive.size() != x.size()) {
    throw InputError("the passive marks (" + std::to_string(passive.size()) + ") do not match the " +
                     std::to_string(x.size()) + " particles");
  }
  // The settled part: the leading passive particles (as many as the caller names), whose cells
  // are kept while their positions stay those of the build that sorted them.
  std::size_t settled = 0;
  if (!any_periodic_ && !passive.empty()) {
    const std::size_t most = std::min(settled_count, x.size());
    while (settled < most && passive[settled]) ++settled;
  }
  if (settled > 0 && !(settled_x_.size() == settled && std::equal(settled_x_.begin(), settled_x_.end(), x.begin()))) {
    settled_x_.assign(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(settled));
    if (!settled_) {
      constexpr AxisBoundary kOpen = AxisBoundary::kOpen;
      const std::array<AxisBoundary, 3> open{kOpen, kOpen, kOpen};  // (only where no axis wraps)
      settled_ = std::make_unique<HashGrid>(origin_, origin_ + length_, open, h_);
    }
    // Too sparse for the dense box: no settled part while these positions last, every particle
    // sorted each build.
    settled_usable_ = settled_->BuildDense(settled_x_, {}, 0, false);
  }
  if (!settled_usable_) settled = 0;
  settled_count_ = settled;
  if (!any_periodic_ && BuildDense(x, passive, settled, true)) {
    path_ = rows_full_ ? Path::kDense : Path::kDenseRows;
    return;
  }
  settled_count_ = 0;
  path_ = Path::kHash;
  Sort(x);
  Gather(x, passive);
}

bool HashGrid::BuildDense(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive,
                          std::size_t first, bool lists) {
  // Particles before `first` (settled scab, in cells of their own) stay out of these cells.
  const std::size_t n = x.size(), m = n - first;
  if (n == 0) return false;
  // Cells of h across y and z, and kDenseSplit narrower columns along x: a particle's candidates
  // are then the 9 rows around its cell, each cut to the (2·kDenseSplit + 1) columns that reach
  // within h of it, 2.25 h of row instead of 3 h. The particles' box in those cells; too sparse
  // a box goes to the hash table instead.
  const double column = cell_size_[0] / kDenseSplit;
  const auto max_column = cells_[0] * kDenseSplit - 1;
  // (Truncation is the floor wherever the clamp keeps the value, as in CellOf.)
  auto column_of = [&](double px) {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>((px - origin_[0]) / column), 0, max_column);
  };
  // Each particle's column, rows (y and z) and the first column within its reach (x − h), once
  // a build: the box, the keys and the lists read them.
  dense_cell_.resize(n);
  // The box of the particles with lists: a passive one (scab) outside it, by more than the
  // candidates' reach, is no one's neighbour and stays out of the cells.
  const bool any_passive = !passive.empty();
  using Box = std::array<std::int64_t, 6>;
  const Box none{std::numeric_limits<std::int64_t>::max(), std::numeric_limits<std::int64_t>::max(),
                 std::numeric_limits<std::int64_t>::max(), -1, -1, -1};
  Box box = ParallelReduce(
      "grid_box", m, none,
      [&](std::size_t k) {
        const std::size_t i = first + k;
        auto c = CellOf(x[i]);
        c[0] = column_of(x[i].x());
        dense_cell_[i] = {static_cast<std::int32_t>(c[0]), static_cast<std::int32_t>(c[1]),
                          static_cast<std::int32_t>(c[2]), static_cast<std::int32_t>(column_of(x[i].x() - h_))};
        if (any_passive && passive[i]) return none;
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
  if (rows > 16 * m && rows > (std::size_t{1} << 16)) return false;
  // Each particle's row and column in the box, or none outside it.
  constexpr std::uint64_t kOutside = ~std::uint64_t{0};
  keys_.resize(n);
  const std::size_t inside_box = ParallelReduce(
      "grid_dense_keys", m, std::size_t{0},
      [&](std::size_t k) {
        const std::size_t i = first + k;
        const auto& c = dense_cell_[i];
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
    for (std::size_t i = first; i < n; ++i) {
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
  if (cells > kDenseSplit * 8 * m && (cells > kDenseSplit * 64 * m || cells > (std::size_t{1} << 18))) return false;
  // Counting sort by the cell, x fastest in a row, so that a row's columns are one range.
  // Stable, so the order is deterministic. Particles outside the box go to one more cell past
  // the end, which no range reads.
  ParallelFor("grid_dense_cells", m, [&](std::size_t k) {
    const std::size_t i = first + k;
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
  for (std::size_t i = first; i < n; ++i) ++cell_start_[keys_[i]];
  for (std::size_t c = 0; c <= cells; ++c) cell_start_[c + 1] += cell_start_[c];
  order_.resize(m);
  for (std::size_t i = n; i-- > first;) order_[--cell_start_[keys_[i]]] = static_cast<std::uint32_t>(i);
  table_.clear();  // the hash table is stale; FindCell is not used on this path
  if (lists) FillLists(x, passive, inside_box, true);
  else CopySorted(x, inside_box);
  return true;
}

int HashGrid::DenseRanges(const std::array<std::int64_t, 3>& c, std::array<std::array<std::uint32_t, 2>, 27>& ranges,
                          DenseRows& rows) const {
  // The up to 9 rows around (y, z), each as its first place in cell_start_ less its first column
  // and its columns, found again only where (y, z) changes (consecutive particles mostly share
  // it; the column changes at every other one).
  if (c[1] != rows.y || c[2] != rows.z) {
    rows.y = c[1];
    rows.z = c[2];
    rows.count = 0;
    const std::int64_t cy = c[1] - box_min_[1], cz = c[2] - box_min_[2];
    const std::int64_t y1 = std::min(cy + 1, box_cells_[1] - 1), z1 = std::min(cz + 1, box_cells_[2] - 1);
    for (std::int64_t z = std::max<std::int64_t>(cz - 1, 0); z <= z1; ++z) {
      for (std::int64_t y = std::max<std::int64_t>(cy - 1, 0); y <= y1; ++y) {
        const auto row = static_cast<std::size_t>(y + box_cells_[1] * z);
        if (rows_full_) {
          const auto at = static_cast<std::int64_t>(row) * box_cells_[0];
          rows.row[rows.count++] = {at, 0, box_cells_[0] - 1};
        } else if (row_hi_[row] >= row_lo_[row]) {
          const std::int64_t at = static_cast<std::int64_t>(row_offset_[row]) - row_lo_[row];
          rows.row[rows.count++] = {at, row_lo_[row], row_hi_[row]};
        }
      }
    }
  }
  const std::int64_t x0 = c[0] - box_min_[0], x1 = c[0] + 2 * kDenseSplit - box_min_[0];
  int nranges = 0;
  for (int r = 0; r < rows.count; ++r) {
    const auto& [at, lo, hi] = rows.row[r];
    const std::int64_t a = std::max(x0, lo), b = std::min(x1, hi);
    if (b < a) continue;
    const std::uint32_t begin = cell_start_[static_cast<std::size_t>(at + a)];
    const std::uint32_t end = cell_start_[static_cast<std::size_t>(at + b + 1)];
    if (end > begin) ranges[nranges++] = {begin, end};
  }
  return nranges;
}

}  // namespace bleedsim::detail
