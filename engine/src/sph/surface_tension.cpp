// Surface tension by the continuum surface force of Brackbill, Kothe & Zemach 1992 on the colour
// field of Müller, Charypar & Gross 2003 (§4.4): n = ∇c marks the free surface, and
// a = σ κ n / ρ with κ = −∇·n̂. The curvature is the divergence of the unit normal (Morris 2000,
// eq. 21, normalised as in his eq. 22) rather than MCG03's −∇²c/|n|: at two particles per kernel
// radius ∇²c is far from zero on flat surfaces and even inside the fluid, and pushed the
// surface layer with tens of m/s² where no force belongs.
#include "sph/stages.h"

#include "core/parallel.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace bleedsim::detail {

void SurfaceTensionMueller2003::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Capillary wave limit (Brackbill et al. 1992, eq. 61): dt ≤ sqrt(ρ Δx³ / (2π σ)).
  s.stage_dt_limit = std::min(
      s.stage_dt_limit, std::sqrt(s.rho0 * std::pow(s.spacing, 3) / (2.0 * std::numbers::pi * sigma_)));
  const double surface = kSurfaceThreshold / s.h;
  const double valid = kNormalThreshold / s.h;

  // Colour gradient n_i = Σ V_j ∇W_ij. The skin counts as blood in proportion to its wetting:
  // fully wetted (1), it hides the surface toward it; not at all (0), it is like air, and the
  // contact line pulls the blood into beads.
  // Volumes are taken at rest (m/ρ0): with m/ρ_j the thinner surface layer weighs more and the
  // gradient turns outward one layer below the surface.
  const double volume = s.mass / s.rho0;
  normals_.resize(n);
  ParallelFor("surface_tension_normals", n, [&](std::size_t i) {
    Eigen::Vector3d grad = Eigen::Vector3d::Zero();
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      grad += volume * s.kernels.Poly6Grad(r, r.squaredNorm());
    }
    s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d& normal) {
      grad += wetting_ * s.wall->Get(WallTables::kColorGradNormal, d) * normal;
    });
    normals_[i] = grad.cast<float>();
  });

  // Curvature κ_i = −∇·n̂ over the neighbours with a defined normal, and the force σ κ n / ρ.
  ParallelFor("surface_tension_force", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) return;
    const Eigen::Vector3d ni = normals_[i].cast<double>();
    const double len_i = ni.norm();
    if (len_i < surface || s.grid.Neighbors(i).size() < kMinNeighbors) return;
    const Eigen::Vector3d ui = ni / len_i;
    double div = 0.0, norm = 0.0;
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d nj = normals_[j].cast<double>();
      const double len_j = nj.norm();
      if (len_j < valid) continue;
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      const double r2 = r.squaredNorm();
      const double vj = s.mass / ps.rho[j];
      const double gs = s.kernels.SpikyGradScalar(r2);  // ∇W_ij = gs · r
      div += vj * (nj / len_j - ui).dot(gs * r);
      norm -= vj * gs * r2;  // −Σ V r·∇W: the kernel's first moment, 3 on a full support
    }
    if (norm <= 0.0) return;
    // Radii of curvature below one spacing, and interfaces thinner than the kernel (|n| > 1/h),
    // are not resolved: clamp both there. Sparse spray (ρ far below ρ0) is divided by ρ0, not
    // its own small density, so it is not flung.
    const double kappa = std::clamp(-3.0 * div / norm, -1.0 / s.spacing, 1.0 / s.spacing);
    const double delta = std::min(len_i, 1.0 / s.h);
    const double rho = std::max<double>(ps.rho[i], s.rho0);
    ps.a[i] += (sigma_ * kappa * delta / rho * ui).cast<float>();
  });
}

}  // namespace bleedsim::detail
