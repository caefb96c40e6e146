// Viscosity of eq. (4) in [UOF] (the Laplacian form of Müller et al. 2003, eq. 14) with a
// per-particle μ, explicit. The pair coefficient is the mean (μ_i + μ_j)/2, so the pair forces
// are equal and opposite and momentum is conserved. Against frozen scab a particle sees a
// no-slip solid with its own μ; against the skin and the domain's walls, a no-slip wall whose
// virtual particles extrapolate the velocity to the wall's (wall_tables.h, kViscNoSlip). The
// sum is scaled to be exact on the rest lattice (SimState::viscosity_correction).
#include "sph/stages.h"

#include "core/parallel.h"

#include <algorithm>

namespace bleedsim::detail {

void ViscosityUeda::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  const float mu_max = ParallelReduce(
      "viscosity_max", n, 0.0f,
      [&](std::size_t i) { return s.IsFrozen(i) ? 0.0f : ps.mu[i]; },
      [](float a, float b) { return std::max(a, b); });
  if (mu_max > 0) {
    // Explicit viscous limit, dt ≤ 0.125 Δx² ρ0 / μ.
    s.stage_dt_limit = std::min(s.stage_dt_limit, 0.125 * s.spacing * s.spacing * s.rho0 / mu_max);
  }
  const bool lengths = s.PairLengthsCurrent();
  const double lap_scale = s.kernels.ViscLaplacian(0.0) / s.h;  // 45/(πh⁶)
  ParallelFor("viscosity", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) return;
    const double mu_i = ps.mu[i];
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    if (lengths) {
      // The pairs' distances as the pressure stage left them: ∇²W = 45/(πh⁶)(h − |r|).
      std::size_t k = s.pair_offset[i];
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const double mu_ij = s.IsFrozen(j) ? mu_i : 0.5 * (mu_i + ps.mu[j]);
        // (A length rounded to float can exceed h by its last bit: no negative Laplacian.)
        const double reach = std::max(0.0, s.h - double(s.pair_length[k++]));
        acc += (mu_ij * s.mass / ps.rho[j] * lap_scale * reach) * (ps.v[j] - ps.v[i]);
      }
    } else {
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
        const double mu_ij = s.IsFrozen(j) ? mu_i : 0.5 * (mu_i + ps.mu[j]);
        acc += (mu_ij * s.mass / ps.rho[j] * s.kernels.ViscLaplacian(r.squaredNorm())) *
               (ps.v[j] - ps.v[i]);
      }
    }
    s.ForEachMovingBoundary(i, [&](double d, const Eigen::Vector3d&, const Eigen::Vector3d& v_wall) {
      acc -= mu_i * s.wall->Get(WallTables::kViscNoSlip, d) * (ps.v[i] - v_wall);
    });
    ps.a[i] += (s.viscosity_correction * acc / ps.rho[i]).cast<float>();
  });
}

}  // namespace bleedsim::detail
