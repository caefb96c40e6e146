// Pressure: the equations of state of Müller et al. 2003 (p = k(ρ − ρ0), eq. 12) and of Becker &
// Teschner 2007 (Tait, p = B((ρ/ρ0)^7 − 1), eq. 6), and the symmetric pressure force with the
// spiky kernel (Monaghan 1992, eq. 3.3; kernel of Müller et al. 2003, eq. 21), with Monaghan's
// artificial viscosity.
#include "sph/stages.h"

#include "core/parallel.h"

#include <algorithm>
#include <cmath>

namespace bleedsim::detail {
namespace {

// Negative pressures are clamped to zero: the free surface would otherwise pull particles into
// clumps (tensile instability); cohesion comes from surface tension and adsorption instead.
template <class Eos>
void PressureForce(SimState& s, Eos eos, double alpha, std::vector<float>& p_over_rho2) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  p_over_rho2.resize(n);
  ParallelFor("pressure_eos", n, [&](std::size_t i) {
    const double rho = ps.rho[i];
    const double p = std::max(0.0, eos(rho));
    ps.p[i] = static_cast<float>(p);
    p_over_rho2[i] = static_cast<float>(p / (rho * rho));
  });
  const double av = alpha * s.sound_speed * s.spacing;
  const double eps2 = 0.01 * s.spacing * s.spacing;
  const bool lengths = s.want_pair_length, deltas = lengths && s.want_pair_delta;
  if (lengths) s.PreparePairLengths();
  const double h = s.h, spiky = s.kernels.SpikyGradConstant();
  ParallelFor("pressure_force", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) return;  // (the viscosity skips it too)
    const double pi_rho2 = p_over_rho2[i];
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    std::size_t k = lengths ? s.pair_offset[i] : 0;
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      const double r2 = r.squaredNorm();
      const double len = std::min(h, std::sqrt(r2));
      // The distance, for the explicit viscosity that follows.
      if (lengths) {
        if (deltas) {
          for (int a = 0; a < 3; ++a) s.pair_delta[a][k] = static_cast<float>(r[a]);
        }
        s.pair_length[k++] = static_cast<float>(len);
      }
      double pair = pi_rho2 + p_over_rho2[j];
      // Artificial viscosity of approaching pairs, Monaghan 1992 eq. (4.1), as in Becker &
      // Teschner 2007 eq. (10): it damps the acoustic noise that blood's small viscosity cannot.
      const double vr = (ps.v[i] - ps.v[j]).dot(r);
      if (vr < 0.0 && av > 0.0) pair += av * (-vr) / (0.5 * (ps.rho[i] + ps.rho[j]) * (r2 + eps2));
      // Spiky gradient of MCG03 eq. (21), −45/(πh⁶)(h − |r|)² r/|r|, on the distance just taken.
      if (len > 0.0) acc -= (s.mass * pair * spiky * (h - len) * (h - len) / len) * r;
    }
    // The boundaries' virtual lattice carries the particle's pressure plus the hydrostatic
    // pressure of its depth below it, p_b = p_i + ρ_i (−g·n)(d + d_b) (the wall pressure of
    // Adami, Hu & Adams 2012, for a wall at rest), never below zero: pushes along the normal.
    s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d& normal) {
      const double grad = s.wall->Get(WallTables::kSpikyGradNormal, d);
      if (grad == 0.0) return;
      const double depth = s.wall->Get(WallTables::kSpikyGradNormalDepth, d) / grad;
      const double rho = ps.rho[i];
      const double p_b = std::max(0.0, ps.p[i] - rho * s.scene.gravity.dot(normal) * depth);
      acc -= (pi_rho2 + p_b / (rho * rho)) * grad * normal;
    });
    // Scaled so that a linear pressure field gives its gradient exactly on the rest lattice
    // (the bare sum gives 0.947 of it at h = 2 spacings: a hydrostatic column 6 % too deep in
    // pressure).
    ps.a[i] += (s.pressure_correction * acc).cast<float>();
  });
}

}  // namespace

void PressureMueller2003::Run(SimState& s) {
  const double k = k_, rho0 = s.rho0;
  PressureForce(s, [k, rho0](double rho) { return k * (rho - rho0); }, s.scene.fluid.artificial_viscosity,
                p_over_rho2_);
}

void PressureTait::Run(SimState& s) {
  const double b = b_, rho0 = s.rho0;
  PressureForce(s, [b, rho0](double rho) {
    const double r = rho / rho0;
    const double r2 = r * r;
    return b * (r2 * r2 * r2 * r - 1.0);
  }, s.scene.fluid.artificial_viscosity, p_over_rho2_);
}

}  // namespace bleedsim::detail
