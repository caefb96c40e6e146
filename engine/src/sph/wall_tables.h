// Skin as a boundary: kernel sums over a virtual fluid lattice behind a planar wall, tabulated by
// the distance d to the wall (the half-space idea of Kulasegaram et al. 2004 and Harada et al. 2007).
#pragma once

#include "sph/kernels.h"

#include <array>
#include <vector>

namespace bleedsim::detail {

/// @brief The skin's contributions to a particle at distance d ∈ [0, h] from it, as if the blood
/// continued behind the skin as a lattice at rest. Normal components are along the skin's
/// outward normal. Zero for d ≥ h.
class WallTables {
 public:
  enum Quantity {
    kDensity,          ///< Σ m W_poly6, kg/m³
    kSpikyGradNormal,  ///< Σ m ∇W_spiky · n, kg/m⁴ (< 0: points into the skin)
    kColorGradNormal,  ///< Σ (m/ρ0) ∇W_poly6 · n, 1/m (< 0)
    kViscLaplacian,    ///< Σ (m/ρ0) ∇²W_visc, 1/m²
    kCount
  };
  WallTables(const KernelsMueller2003& kernels, double spacing, double mass, double rho0);
  double Get(Quantity q, double d) const {
    if (d >= h_) return 0.0;
    const double s = std::max(d, 0.0) * inv_step_;
    const auto k = static_cast<std::size_t>(s);
    const double f = s - static_cast<double>(k);
    const auto& t = tables_[q];
    return t[k] + f * (t[k + 1] - t[k]);
  }

 private:
  static constexpr int kSamples = 64;
  double h_, inv_step_;
  std::array<std::vector<double>, kCount> tables_;
};

/// @brief Particle mass that makes a full cubic lattice at `spacing` have density rho0 exactly.
double LatticeMass(const KernelsMueller2003& kernels, double spacing, double rho0);

}  // namespace bleedsim::detail
