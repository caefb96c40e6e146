// Divergence-free SPH of Bender & Koschier 2015/2017 ("Divergence-free SPH for incompressible
// and viscous fluids", TVCG 2017, algorithms 2 and 3): two pressure solvers on the velocities.
// At the start of a step the divergence-free solver makes Dρ/Dt vanish; once dt is known and every
// other force applied, the constant-density solver corrects the velocities until the predicted
// density ρ + dt·Dρ/Dt is within `target` of ρ0. Both use the factor α_i = ρ_i / (|Σ m∇W_ij|² +
// Σ |m∇W_ij|²), here folded into K_i = κ_i/ρ_i. Only compression is corrected: the free surface
// pulls nothing. The skin and walls enter through the virtual lattice's gradient sum.
#include "sph/stages.h"

#include "core/parallel.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace bleedsim::detail {

using Eigen::Vector3d;

float PressureDfsph::DensityRate(const SimState& s, std::size_t i) const {
  // On the single-precision copy of the velocities that the solvers keep in step with ps.v.
  const Eigen::Vector3f vi = vf_[i];
  float rate = vi.dot(boundary_grad_[i]);
  for (std::size_t k = s.pair_offset[i], e = s.pair_offset[i + 1]; k < e; ++k) {
    rate += (vi - vf_[pair_j_[k]]).dot(pair_grad_[k]);
  }
  return rate;
}

void PressureDfsph::Correct(SimState& s, double dt) {
  auto& ps = s.ps;
  ParallelFor("dfsph_correct", ps.Size(), [&](std::size_t i) {
    if (s.IsFrozen(i)) return;
    const float ki = k_[i];
    Eigen::Vector3f dv = ki * boundary_grad_[i];
    for (std::size_t k = s.pair_offset[i], e = s.pair_offset[i + 1]; k < e; ++k) {
      dv += (ki + k_[pair_j_[k]]) * pair_grad_[k];
    }
    ps.v[i] -= dt * dv.cast<double>();
    vf_[i] = ps.v[i].cast<float>();
  });
}

void PressureDfsph::CopyVelocities(const SimState& s) {
  vf_.resize(s.ps.Size());
  ParallelFor("dfsph_copy", s.ps.Size(), [&](std::size_t i) { vf_[i] = s.ps.v[i].cast<float>(); });
}

void PressureDfsph::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Each pair's m∇W_ij once a step (the solvers' iterations reuse it), the factors, and with them
  // the density rates that start the divergence-free solve.
  s.PreparePairLengths();
  pair_j_.resize(s.pair_offset[n]);
  pair_grad_.resize(s.pair_offset[n]);
  denominator_.resize(n);
  boundary_grad_.resize(n);
  k_.assign(n, 0.0f);
  CopyVelocities(s);
  const double dt = s.dt;
  const double w0 = s.kernels.Poly6(0.0);
  const auto h = static_cast<float>(s.h), h2 = h * h;
  const auto grad_scale = static_cast<float>(s.mass * s.kernels.SpikyGradConstant());
  const double rate_sum = ParallelReduce(
      "dfsph_factor", n, 0.0,
      [&](std::size_t i) {
        // The density of MCG03 eq. (3) with the walls' share (DensityMueller2003, which this
        // pass replaces), and the walls' gradient sum.
        Vector3d boundary = Vector3d::Zero();
        double rho = 0.0;
        s.ForEachBoundary(i, [&](double d, const Vector3d& normal) {
          boundary += s.wall->Get(WallTables::kSpikyGradNormal, d) * normal;
          rho += s.wall->Get(WallTables::kDensity, d);
        });
        boundary_grad_[i] = boundary.cast<float>();
        // In single precision, as stored: m∇W = m·(−45/(πh⁶))(h − |r|)² r/|r|.
        const Eigen::Vector3f vi = vf_[i];
        std::size_t k = s.pair_offset[i];
        Eigen::Vector3f sum = boundary_grad_[i];
        float squares = 0.0f, rate = vi.dot(boundary_grad_[i]);
        double kernel_sum = w0;
        for (const std::uint32_t j : s.grid.Neighbors(i)) {
          const Vector3d rd = s.grid.Delta(ps.x[i], ps.x[j]);
          kernel_sum += s.kernels.Poly6(rd.squaredNorm());
          const Eigen::Vector3f r = rd.cast<float>();
          const float r2 = r.squaredNorm();
          Eigen::Vector3f g = Eigen::Vector3f::Zero();
          if (r2 < h2 && r2 > 0.0f) {
            const float len = std::sqrt(r2);
            g = (grad_scale * (h - len) * (h - len) / len) * r;
            s.pair_length[k] = len;
          } else {
            s.pair_length[k] = r2 > 0.0f ? h : 0.0f;  // beyond the support: no pair term
          }
          pair_j_[k] = j;
          pair_grad_[k++] = g;
          sum += g;
          squares += g.squaredNorm();
          rate += (vi - vf_[j]).dot(g);
        }
        ps.rho[i] = static_cast<float>(s.mass * kernel_sum + rho);
        denominator_[i] = std::max(double(sum.squaredNorm()) + squares, 1e-6 * s.rho0 * s.rho0 / (s.h * s.h));
        ps.p[i] = 0.0f;
        if (dt <= 0 || s.IsFrozen(i)) return 0.0;
        const double positive = std::max(0.0f, rate);
        k_[i] = static_cast<float>(positive / (dt * denominator_[i]));
        return positive;
      },
      [](double a, double b) { return a + b; });
  // Divergence-free solver on the velocities the last step left (Bender & Koschier alg. 2).
  if (dt <= 0) return;
  const double count = std::max<double>(1.0, static_cast<double>(n));
  double mean_rate = rate_sum / count;
  int iterations = 0;
  for (; iterations < max_iterations_; ++iterations) {
    if (iterations > 0) {
      mean_rate = ParallelReduce(
          "dfsph_divergence", n, 0.0,
          [&](std::size_t i) {
            if (s.IsFrozen(i)) {
              k_[i] = 0.0f;
              return 0.0;
            }
            const double rate = std::max(0.0f, DensityRate(s, i));
            k_[i] = static_cast<float>(rate / (dt * denominator_[i]));
            return rate;
          },
          [](double a, double b) { return a + b; }) / count;
      if (mean_rate * dt / s.rho0 < target_) break;
    }
    Correct(s, dt);
  }
  s.pressure_iterations = std::max(s.pressure_iterations, iterations);
}

void PressureDfsph::SolveDensity(SimState& s, double dt) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  const auto t0 = std::chrono::steady_clock::now();
  CopyVelocities(s);  // integration and viscosity changed them
  int iterations = 0;
  double error = 0.0;
  for (; iterations < max_iterations_; ++iterations) {
    error = ParallelReduce(
        "dfsph_density", n, 0.0,
        [&](std::size_t i) {
          if (s.IsFrozen(i)) {
            k_[i] = 0.0f;
            return 0.0;
          }
          const double excess = std::max(0.0, ps.rho[i] + dt * DensityRate(s, i) - s.rho0);
          const double k = excess / (dt * dt * denominator_[i]);
          k_[i] = static_cast<float>(k);
          ps.p[i] = static_cast<float>(k * ps.rho[i] * ps.rho[i]);  // p = κρ, κ = K·ρ
          return excess;
        },
        [](double a, double b) { return a + b; }) / std::max<double>(1.0, static_cast<double>(n)) / s.rho0;
    if (error < target_ && iterations > 0) break;
    Correct(s, dt);
  }
  s.pressure_iterations = std::max(s.pressure_iterations, iterations);
  s.pressure_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace bleedsim::detail
