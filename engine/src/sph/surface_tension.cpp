// Surface tension of Akinci, Akinci & Teschner 2013 ("Versatile surface tension and adhesion
// for SPH fluids"): a cohesion force with their spline kernel C (eq. 2) and a curvature force on
// the colour-field normals n_i = h Σ_j V_j ∇W_ij of Müller et al. 2003 (eq. 3–5), both
// symmetric, scaled by K_ij = 2ρ0/(ρ_i + ρ_j) (eq. 6, at most 2). Pair forces cancel, so momentum is kept.
// The coefficient γ comes from the physical σ through the calibration in stages.h.
#include "sph/stages.h"

#include "core/parallel.h"
#include "sph/color_field.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace bleedsim::detail {
namespace {

// Cohesion spline of Akinci et al. 2013, eq. (2); c = 32/(πh⁹), h6 = h⁶/64.
double Cohesion(double r, double h, double c, double h6) {
  if (r >= h || r <= 0.0) return 0.0;
  const double t = (h - r) * (h - r) * (h - r) * r * r * r;
  return 2.0 * r > h ? c * t : c * (2.0 * t - h6);
}

}  // namespace

void SurfaceTensionAkinci2013::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Capillary wave limit (Brackbill et al. 1992, eq. 61): dt ≤ sqrt(ρ Δx³ / (2π σ)).
  s.stage_dt_limit = std::min(
      s.stage_dt_limit, std::sqrt(s.rho0 * std::pow(s.spacing, 3) / (2.0 * std::numbers::pi * sigma_)));
  const double gamma = GammaFor(sigma_, s.rho0, s.spacing);
  const double c_coh = 32.0 / (std::numbers::pi * std::pow(s.h, 9));
  const double h6_coh = std::pow(s.h, 6) / 64.0;

  // Colour-field normals; the skin counts as blood in proportion to its wetting.
  normals_.resize(n);
  // Scab is solid: it has no list and no colour normal.
  ParallelFor("surface_tension_normals", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    normals_[i] = (s.h * ColorGradient(s, i, wetting_)).cast<float>();
  });
  s.color_normals = &normals_;
  s.color_normals_weight = wetting_;
  s.color_normals_step = s.step;

  // The pairs' lengths from the pressure stage where it made them this step (DFSPH always).
  const bool lengths = s.PairLengthsCurrent();
  ParallelFor("surface_tension_force", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    const Eigen::Vector3d ni = normals_[i].cast<double>();
    const float* len_of = lengths ? s.pair_length.data() + s.pair_offset[i] : nullptr;
    std::size_t c = 0;
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      const double len = len_of ? double(len_of[c++]) : r.norm();
      if (len <= 1e-12) continue;
      // K_ij of eq. (6) doubles the force at the surface; capped there, so that sparse pairs
      // (spray) are not pulled harder than a surface.
      const double k_ij = 2.0 * s.rho0 / std::max(double(ps.rho[i]) + ps.rho[j], s.rho0);
      const Eigen::Vector3d cohesion = s.mass * Cohesion(len, s.h, c_coh, h6_coh) / len * r;
      // Scab is a solid: it holds fresh blood by cohesion (Akinci's adhesion to a boundary) but
      // has no free surface to straighten.
      if (s.IsFrozen(j)) {
        acc -= gamma * k_ij * cohesion;
        continue;
      }
      const Eigen::Vector3d curvature = ni - normals_[j].cast<double>();
      acc -= gamma * k_ij * (cohesion + curvature);
    }
    ps.a[i] += acc.cast<float>();
  });
}

}  // namespace bleedsim::detail
