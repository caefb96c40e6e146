// Uniform neighbour grid with cell size ≥ h, Morton-ordered cells and per-particle neighbour lists.
#pragma once

#include <bleedsim/scene.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <iterator>
#include <memory>
#include <vector>

namespace bleedsim::detail {

/// @brief The neighbour indices of one particle, stored in 16 bits while the particle count
/// allows it (up to 65,536) and in 32 bits beyond.
class NeighborSpan {
 public:
  class Iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = std::uint32_t;
    using difference_type = std::ptrdiff_t;
    using pointer = const std::uint32_t*;
    using reference = std::uint32_t;
    Iterator(const std::uint16_t* p16, const std::uint32_t* p32) : p16_(p16), p32_(p32) {}
    std::uint32_t operator*() const { return p16_ ? *p16_ : *p32_; }
    Iterator& operator++() {
      if (p16_) ++p16_;
      else ++p32_;
      return *this;
    }
    Iterator operator++(int) {
      Iterator old = *this;
      ++*this;
      return old;
    }
    bool operator==(const Iterator& o) const { return p16_ == o.p16_ && p32_ == o.p32_; }
    bool operator!=(const Iterator& o) const { return !(*this == o); }

   private:
    const std::uint16_t* p16_;
    const std::uint32_t* p32_;
  };
  NeighborSpan(const std::uint16_t* p16, const std::uint32_t* p32, std::size_t n)
      : p16_(p16), p32_(p32), n_(n) {}
  Iterator begin() const { return {p16_, p32_}; }
  Iterator end() const { return {p16_ ? p16_ + n_ : nullptr, p32_ ? p32_ + n_ : nullptr}; }
  std::size_t size() const { return n_; }
  /// @brief Calls fn(indices) with the raw index array (const uint16_t* or const uint32_t*), so
  /// that a hot loop indexes it directly instead of testing the width at every step.
  template <class Fn>
  void Visit(Fn&& fn) const {
    if (p16_) fn(p16_);
    else fn(p32_);
  }

 private:
  const std::uint16_t* p16_;
  const std::uint32_t* p32_;
  std::size_t n_;
};

/// @brief Finds, for every particle, the others within the support radius h. Cells are
/// anchored at the domain's minimum corner; a periodic axis wraps (minimum image).
class HashGrid {
 public:
  /// @throw InputError when a periodic axis is shorter than three radii.
  HashGrid(const Vec3& domain_min, const Vec3& domain_max,
           const std::array<AxisBoundary, 3>& boundary, double h);

  /// @brief Rebuilds cells and neighbour lists for positions x. A particle marked in `passive`
  /// (a byte each; empty: none marked) gets an empty list of its own but is found in the lists of
  /// the unmarked ones, which are complete: congealed scab, a solid whose own sums no stage
  /// takes. The marked particles among the first `settled_count` (settled scab, kept first in the
  /// store) keep the cells of the last build that sorted them while their positions are those of
  /// that build: each build then sorts only the others (on open axes).
  void Build(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive = {},
             std::size_t settled_count = 0);
  /// @brief Sorts particles by cell only (MortonOrder() is then valid; Neighbors() is not).
  void Sort(const std::vector<Eigen::Vector3d>& x);
  /// @brief Particle indices in Morton order of their cells, valid after Sort() (after Build() it
  /// is the lists' own cell order, Morton or, on the dense path, row-major).
  const std::vector<std::uint32_t>& MortonOrder() const { return order_; }
  /// @brief Particles the last Build() listed (Neighbors(i) is valid for i below it).
  std::size_t Listed() const { return count_.size(); }
  /// @brief Neighbours of particle i within h, excluding i itself.
  NeighborSpan Neighbors(std::size_t i) const {
    const std::size_t b = i >> kBlockShift;
    if (narrow_) return {blocks16_[b].data() + begin_[i], nullptr, count_[i]};
    return {nullptr, blocks32_[b].data() + begin_[i], count_[i]};
  }
  /// @brief x_i − x_j, with the minimum image on periodic axes.
  Eigen::Vector3d Delta(const Eigen::Vector3d& xi, const Eigen::Vector3d& xj) const {
    Eigen::Vector3d d = xi - xj;
    if (any_periodic_) {
      for (int a = 0; a < 3; ++a) {
        if (!periodic_[a]) continue;
        if (d[a] > 0.5 * length_[a]) d[a] -= length_[a];
        else if (d[a] < -0.5 * length_[a]) d[a] += length_[a];
      }
    }
    return d;
  }
  double H() const { return h_; }
  /// @brief How the last Build() sorted: a dense box of cells, the box's rows cut to their
  /// occupied columns, or the hash table.
  enum class Path { kDense, kDenseRows, kHash };
  Path LastPath() const { return path_; }
  bool AnyPeriodic() const { return any_periodic_; }
  /// @brief Whether the open-axes filter may use AVX2 where the CPU has it (default true; tests
  /// turn it off to check the portable filter).
  void SetVectorFilter(bool on) { vector_filter_ = on; }
  std::size_t Bytes() const;
  std::size_t PairCount() const;

 private:
  static constexpr int kBlockShift = 7;  // 128 particles per neighbour-list block
  static constexpr int kDenseSplit = 4;  // the dense path's columns per cell along x
  std::array<std::int64_t, 3> CellOf(const Eigen::Vector3d& x) const;
  std::uint64_t KeyOf(std::array<std::int64_t, 3> c) const;
  std::int64_t FindCell(std::uint64_t key) const;
  void Gather(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive);
  /// @brief Counting sort of particles first … n − 1 on a dense array of their box of cells, then
  /// (with `lists`) the lists; false (nothing done) when the box holds too many empty cells.
  bool BuildDense(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive, std::size_t first,
                  bool lists);
  /// @brief The rows around a (y, z) cell that DenseRanges last looked up: each as
  /// {cell_start_ place less its first column, first column, last column}.
  struct DenseRows {
    std::int64_t y = -1, z = -1;
    int count = 0;
    std::array<std::array<std::int64_t, 3>, 9> row{};
  };
  /// @brief The sorted-order ranges of the dense path's candidates around key c (first column
  /// within reach, y and z cells), one a row; `rows` keeps the rows of the last (y, z) asked.
  int DenseRanges(const std::array<std::int64_t, 3>& c, std::array<std::array<std::uint32_t, 2>, 27>& ranges,
                  DenseRows& rows) const;
  /// @brief Copies the positions of the first `sorted` places of the cell order, by axis.
  void CopySorted(const std::vector<Eigen::Vector3d>& x, std::size_t sorted);
  /// @brief The neighbour lists, from each particle's cell (on the `dense` path its key) and the
  /// candidate ranges around it, which lie within the first `sorted` places of the cell order, and
  /// from the settled part's cells.
  void FillLists(const std::vector<Eigen::Vector3d>& x, const std::vector<std::uint8_t>& passive, std::size_t sorted,
                 bool dense);
  /// @brief The sorted-order ranges of the occupied cells around cell c, merged where adjacent.
  int NeighborRanges(const std::array<std::int64_t, 3>& c, std::array<std::array<std::uint32_t, 2>, 27>& ranges) const;

  Vec3 origin_;
  Eigen::Vector3d length_;
  Eigen::Vector3d cell_size_;
  std::array<std::int64_t, 3> cells_{};
  std::array<bool, 3> periodic_{};
  bool any_periodic_ = false;
  bool vector_filter_ = true;
  double h_;

  std::vector<std::uint64_t> keys_;  // per particle
  std::vector<std::uint32_t> order_;  // particle indices in cell order
  std::vector<float> sx_, sy_, sz_;  // positions in cell order
  // The dense path: the box of cells, and in it the rows of cells along x (by y and z), each
  // only from its first occupied column to its last: a row's columns [lo, hi] are cells
  // row_offset_ + (column − lo) of cell_start_, each cell's first sorted place (the end, n).
  std::array<std::int64_t, 3> box_min_{}, box_cells_{};
  std::vector<std::int32_t> row_lo_, row_hi_;  // box columns; an empty row has lo > hi
  std::vector<std::uint32_t> row_offset_;
  std::vector<std::array<std::int32_t, 4>> dense_cell_;  // column, y and z cells, column of x − h
  // The settled part: its own cells (dense path, no lists) over the positions it was sorted at.
  std::unique_ptr<HashGrid> settled_;
  std::vector<Eigen::Vector3d> settled_x_;
  bool settled_usable_ = false;    // the settled positions fit the dense box
  std::size_t settled_count_ = 0;  // the last build's settled particles (0: none)
  bool rows_full_ = true;  // every row spans the box: row r starts at r·box_cells_[0]
  Path path_ = Path::kHash;
  std::vector<std::uint32_t> cell_start_;
  struct Slot {
    std::uint64_t key;
    std::uint32_t begin, end;
  };
  std::vector<Slot> table_;  // open addressing, key ~0 empty
  std::uint64_t table_mask_ = 0;
  bool narrow_ = true;  // indices fit in 16 bits
  std::vector<std::vector<std::uint16_t>> blocks16_;
  std::vector<std::vector<std::uint32_t>> blocks32_;
  std::vector<std::uint32_t> begin_;
  std::vector<std::uint16_t> count_;
};

}  // namespace bleedsim::detail
