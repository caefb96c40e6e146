// Hardening of [UOF] §2.3 and fig. 1: each step every particle is classed by its distance from
// the blood's free surface (surface, subsurface, interior); its timer advances at that class's
// rate; μ rises from μ_fresh at t_start to μ_congealed at t_congealed.
#include "sph/stages.h"

#include "core/parallel.h"
#include "sph/color_field.h"

#include <algorithm>
#include <cmath>

namespace bleedsim::detail {

double HardeningUeda::Viscosity(const HardeningParams& p, double mu_fresh, double timer) {
  const double s = std::clamp((timer - p.t_start) / (p.t_congealed - p.t_start), 0.0, 1.0);
  if (p.curve == "loglinear") return mu_fresh * std::pow(p.mu_congealed / mu_fresh, s);
  return mu_fresh + s * (p.mu_congealed - mu_fresh);
}

void HardeningUeda::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Scab is solid: not part of the blood's free surface.
  surface_.assign(n, 0);
  // Free surface: the colour gradient (with the skin counted as wetted) is large.
  const double threshold = kSurfaceThreshold / s.h;
  // The gradient at the step's start, from surface tension where it counted the skin as wetted
  // too: a layer classed one step late, against a second pass over every pair.
  const bool reuse = s.color_normals && s.color_normals_step == s.step && s.color_normals_weight == 1.0 &&
                     s.color_normals->size() == n;
  ParallelFor("hardening_surface", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    const Eigen::Vector3d grad =
        reuse ? Eigen::Vector3d((*s.color_normals)[i].cast<double>() / s.h) : ColorGradient(s, i, 1.0);
    // Sparse particles (spray, lone drops: the support is mostly empty) are surface too.
    surface_[i] = (grad.norm() >= threshold || ps.rho[i] < kSparseDensity * s.rho0) ? 1 : 0;
  });
  // Subsurface: within one kernel radius of a surface particle. Then advance the timers.
  const double rates[3] = {p_.rate_surface, p_.rate_subsurface, p_.rate_interior};
  const double dt_timer = s.dt * p_.time_scale;
  // Congealed: its layer, timer and μ stay as they froze.
  ParallelFor("hardening_timer", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    Layer layer = Layer::kInterior;
    if (surface_[i]) {
      layer = Layer::kSurface;
    } else {
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        if (surface_[j]) {
          layer = Layer::kSubsurface;
          break;
        }
      }
    }
    ps.layer[i] = layer;
    ps.timer[i] += static_cast<float>(rates[static_cast<int>(layer)] * dt_timer);
    ps.mu[i] = static_cast<float>(Viscosity(p_, mu_fresh_, ps.timer[i]));
    if (s.IsFrozen(i)) ps.v[i].setZero();  // congealed now: it stops where it is
  });
}

}  // namespace bleedsim::detail
