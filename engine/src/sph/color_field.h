// The colour field's gradient of Müller, Charypar & Gross 2003 (eq. 15), shared by the stages
// that need the free surface (surface tension, hardening's layers).
#pragma once

#include "sim/sim_state.h"

#include <algorithm>

namespace bleedsim::detail {

/// @brief ∇c_i = Σ_j (m/ρ_j) ∇W_poly6(x_i − x_j), with the boundaries (skin, walls) counted as
/// blood by `boundary_weight` (1: fully, 0: like air). Points into the blood; ~1/h on a surface.
/// A sparse neighbour (spray, a lone drop: ρ_j < ρ0/2) counts with the volume m/(ρ0/2), not
/// m/ρ_j, which would grow without bound as its support empties and fling it.
/// Where the pressure stage left this step's pair offsets, the sum runs on them in float.
inline Eigen::Vector3d ColorGradient(const SimState& s, std::size_t i, double boundary_weight) {
  const auto& ps = s.ps;
  Eigen::Vector3d grad = Eigen::Vector3d::Zero();
  const float rho_min = static_cast<float>(0.5 * s.rho0);
  if (s.PairDeltasCurrent()) {
    // Σ (m/ρ_j)(h² − r²)² r, times ∇W_poly6's constant −6·315/(64πh⁹) once.
    const std::size_t k0 = s.pair_offset[i];
    const float* dx = s.pair_delta[0].data() + k0;
    const float* dy = s.pair_delta[1].data() + k0;
    const float* dz = s.pair_delta[2].data() + k0;
    const auto h2 = static_cast<float>(s.h * s.h), mass = static_cast<float>(s.mass);
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    std::size_t c = 0;
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3f r(dx[c], dy[c], dz[c]);
      ++c;
      const float q = h2 - r.squaredNorm();
      if (q > 0.0f) sum += (mass / std::max(ps.rho[j], rho_min) * q * q) * r;
    }
    grad = (-6.0 * s.kernels.Poly6Constant()) * sum.cast<double>();
  } else {
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      grad += (s.mass / std::max(ps.rho[j], rho_min)) * s.kernels.Poly6Grad(r, r.squaredNorm());
    }
  }
  s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d& normal) {
    grad += boundary_weight * s.wall->Get(WallTables::kColorGradNormal, d) * normal;
  });
  return grad;
}

}  // namespace bleedsim::detail
