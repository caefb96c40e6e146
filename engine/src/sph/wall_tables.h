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
    /// Σ m ∇W_spiky · n (d + d_b), kg/m³: the same weighted by each virtual particle's depth below
    /// the particle, for the hydrostatic pressure of the virtual lattice (Adami et al. 2012).
    kSpikyGradNormalDepth,
    kColorGradNormal,  ///< Σ (m/ρ0) ∇W_poly6 · n, 1/m (< 0)
    kViscLaplacian,    ///< Σ (m/ρ0) ∇²W_visc, 1/m²
    /// Σ (m/ρ0) ∇²W_visc (1 + β), 1/m²: the virtual particle at depth d_b behind the wall moves at
    /// −β = −min(1.5, d_b/d) times the particle's velocity relative to the wall, so the velocity
    /// extrapolates to the wall's own at the wall (no slip; Morris, Fox & Zhu 1997).
    kViscNoSlip,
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

/// @brief What the discrete operators give on a rest lattice of particles of `mass`, over what
/// they should: `pressure` for Σ (m/ρ0) (p_j − p_i) ∇W_spiky with p = y (the y component; 1
/// wanted), `viscosity` for Σ (m/ρ0) (v_j − v_i) ∇²W_visc with v = y² (2 wanted). At h = 2
/// spacings they are 0.947 and 0.979 of the exact values.
struct LatticeSums {
  double pressure = 1.0, viscosity = 1.0;
};
LatticeSums LatticeOperatorSums(const KernelsMueller2003& kernels, double spacing, double mass, double rho0);

}  // namespace bleedsim::detail
