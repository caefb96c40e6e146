// Uniform neighbour grid with cell size ≥ h, Morton-ordered cells and per-particle neighbour lists.
#pragma once

#include <bleedsim/scene.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace bleedsim::detail {

/// @brief Finds, for every particle, the others within the support radius h. Cells are
/// anchored at the domain's minimum corner; a periodic axis wraps (minimum image).
class HashGrid {
 public:
  /// @throw InputError when a periodic axis is shorter than three radii.
  HashGrid(const Vec3& domain_min, const Vec3& domain_max,
           const std::array<AxisBoundary, 3>& boundary, double h);

  /// @brief Rebuilds cells and neighbour lists for positions x.
  void Build(const std::vector<Eigen::Vector3d>& x);
  /// @brief Sorts particles by cell only (MortonOrder() is then valid; Neighbors() is not).
  void Sort(const std::vector<Eigen::Vector3d>& x);
  /// @brief Particle indices in Morton order of their cells (valid after Build() or Sort()).
  const std::vector<std::uint32_t>& MortonOrder() const { return order_; }
  /// @brief Neighbours of particle i within h, excluding i itself.
  std::span<const std::uint32_t> Neighbors(std::size_t i) const {
    const auto& list = blocks_[i >> kBlockShift];
    return {list.data() + begin_[i], count_[i]};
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
  std::size_t Bytes() const;
  std::size_t PairCount() const;

 private:
  static constexpr int kBlockShift = 7;  // 128 particles per neighbour-list block
  std::array<std::int64_t, 3> CellOf(const Eigen::Vector3d& x) const;
  std::uint64_t KeyOf(std::array<std::int64_t, 3> c) const;
  std::int64_t FindCell(std::uint64_t key) const;
  void Gather(const std::vector<Eigen::Vector3d>& x);

  Vec3 origin_;
  Eigen::Vector3d length_;
  Eigen::Vector3d cell_size_;
  std::array<std::int64_t, 3> cells_{};
  std::array<bool, 3> periodic_{};
  bool any_periodic_ = false;
  double h_;

  std::vector<std::uint64_t> keys_;  // per particle
  std::vector<std::uint32_t> order_;  // particle indices in cell order
  std::vector<Eigen::Vector3f> sorted_x_;  // positions in cell order
  struct Slot {
    std::uint64_t key;
    std::uint32_t begin, end;
  };
  std::vector<Slot> table_;  // open addressing, key ~0 empty
  std::uint64_t table_mask_ = 0;
  std::vector<std::vector<std::uint32_t>> blocks_;
  std::vector<std::uint32_t> begin_;
  std::vector<std::uint16_t> count_;
};

}  // namespace bleedsim::detail
