// Implicit viscosity of Weiler, Koschier, Brand & Bender 2018 ("A physically consistent implicit
// viscosity solver for SPH fluids"), eq. (12) with per-particle μ:
//   a_i = 2(d + 2) Σ_j (μ_ij m / (ρ_i ρ_j)) (v_ij · x_ij) / (|x_ij|² + 0.01h²) ∇W_ij,
// integrated backward: (I + dt·L) v' = v*, L the 3×3-block graph Laplacian of that sum (symmetric,
// positive semi-definite), solved matrix-free by conjugate gradients with a block-Jacobi
// preconditioner, warm-started from v*. Frozen scab is a no-slip solid at rest; the skin and
// walls are no-slip by the explicit solver's wall table (kViscNoSlip), on the diagonal.
#include "sph/stages.h"

#include "core/parallel.h"

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace bleedsim::detail {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kExplicitStiffness = 0.01;

}  // namespace

ViscosityWeiler2018::ViscosityWeiler2018(const KernelsMueller2003& kernels, double spacing, double tolerance,
                                         int max_iterations)
    : tolerance_(tolerance), max_iterations_(max_iterations) {
  // With the spiky kernel at h = 2 spacings, eq. (12)'s sum gives 0.65 of ∇²v on a rest lattice
  // (v = (y², 0, 0): 1.31 for 2); scale it to 2, as LatticeMass does for the density. Without
  // this, Poiseuille flow ran 1.46 times too fast.
  double sum = 0.0;
  const double h = kernels.H();
  const int reach = static_cast<int>(std::ceil(h / spacing));
  for (int i = -reach; i <= reach; ++i) {
    for (int j = -reach; j <= reach; ++j) {
      for (int k = -reach; k <= reach; ++k) {
        if (i == 0 && j == 0 && k == 0) continue;
        const Vector3d xij = -spacing * Vector3d(i, j, k);  // x_i − x_j, x_i at the origin
        const double r2 = xij.squaredNorm();
        if (r2 >= h * h) continue;
        const Vector3d vij(-xij.y() * xij.y(), 0.0, 0.0);  // v_i − v_j for v = (y², 0, 0)
        const Vector3d grad = kernels.SpikyGradScalar(r2) * xij;
        sum += 10.0 * std::pow(spacing, 3) * vij.dot(xij) / (r2 + 0.01 * h * h) * grad.x();
      }
    }
  }
  correction_ = 2.0 / sum;
}

double ViscosityWeiler2018::PairCoefficient(const SimState& s, std::size_t i, std::uint32_t j,
                                            const Vector3d& r) const {
  const double mu_i = s.ps.mu[i];
  const double mu_ij = s.IsFrozen(j) ? mu_i : 0.5 * (mu_i + s.ps.mu[j]);
  const double r2 = r.squaredNorm();
  // 2(d + 2) = 10 in 3D; SpikyGradScalar is (dW/dr)/r ≤ 0, so the coefficient is ≥ 0.
  return -10.0 * correction_ * mu_ij * s.mass / (double(s.ps.rho[i]) * s.ps.rho[j]) *
         s.kernels.SpikyGradScalar(r2) / (r2 + 0.01 * s.h * s.h);
}

double ViscosityWeiler2018::WallFriction(const SimState& s, std::size_t i, Vector3d& pull) {
  double wall = 0.0;
  pull.setZero();
  s.ForEachMovingBoundary(i, [&](double d, const Vector3d&, const Vector3d& v_wall) {
    const double f = s.viscosity_correction * s.ps.mu[i] * s.wall->Get(WallTables::kViscNoSlip, d) / s.ps.rho[i];
    wall += f;
    pull += f * v_wall;
  });
  return wall;
}

void ViscosityWeiler2018::Solve(SimState& s, double dt) {
  const auto t0 = std::chrono::steady_clock::now();
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Far inside the explicit limit (dt·μ/(ρ0Δx²) ≤ kExplicitStiffness, a twelfth of the explicit
  // solver's 0.125: at 0.05 a forward step already let a μ = 0.35 Pa·s block jitter at 0.4 m/s)
  // one forward step v = v* − dt·L v* is as good and many times cheaper: fresh blood at the
  // pressure's step. Stiffer blood gets the backward solve.
  const float mu_max = ParallelReduce(
      "viscosity_max", n, 0.0f, [&](std::size_t i) { return s.IsFrozen(i) ? 0.0f : ps.mu[i]; },
      [](float a, float b) { return std::max(a, b); });
  if (dt * mu_max / (s.rho0 * s.spacing * s.spacing) <= kExplicitStiffness) {
    b_.assign(ps.v.begin(), ps.v.end());
    ParallelFor("viscosity_forward", n, [&](std::size_t i) {
      if (s.IsFrozen(i)) return;
      Vector3d pull;
      Vector3d lv = WallFriction(s, i, pull) * b_[i] - pull;
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
        const Vector3d vj = s.IsFrozen(j) ? Vector3d::Zero() : b_[j];
        lv += PairCoefficient(s, i, j, r) * r * r.dot(b_[i] - vj);
      }
      ps.v[i] = b_[i] - dt * lv;
    });
    s.viscosity_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return;
  }
  // The pairs' dt·c_ij·x_ij (as √(dt·c)·x_ij, so the block is its outer product), stored once
  // per solve: every CG iteration reuses them.
  offset_.resize(n + 1);
  offset_[0] = 0;
  for (std::size_t i = 0; i < n; ++i) offset_[i + 1] = offset_[i] + s.grid.Neighbors(i).size();
  pair_.resize(offset_[n]);
  pair_j_.resize(offset_[n]);
  // The operator y = (I + dt·L) x, over all particles (frozen ones are held at 0).
  auto apply = [&](const std::vector<Vector3d>& x, std::vector<Vector3d>& y) {
    ParallelFor("viscosity_apply", n, [&](std::size_t i) {
      if (s.IsFrozen(i)) {
        y[i].setZero();
        return;
      }
      Vector3d sum = x[i] * (1.0 + dt * wall_[i]);
      for (std::size_t k = offset_[i]; k < offset_[i + 1]; ++k) {
        const std::uint32_t j = pair_j_[k];
        const Vector3d e = pair_[k].cast<double>();
        const Vector3d xj = s.IsFrozen(j) ? Vector3d::Zero() : x[j];
        sum += e * e.dot(x[i] - xj);
      }
      y[i] = sum;
    });
  };
  // Block-Jacobi: the inverse of each particle's 3×3 diagonal block; the wall's friction.
  wall_.assign(n, 0.0);
  wall_pull_.assign(n, Vector3d::Zero());
  precond_.resize(n);
  ParallelFor("viscosity_precondition", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) {
      precond_[i].setZero();
      return;
    }
    wall_[i] = WallFriction(s, i, wall_pull_[i]);
    Matrix3d block = Matrix3d::Identity() * (1.0 + dt * wall_[i]);
    std::size_t k = offset_[i];
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      const Vector3d e = std::sqrt(dt * PairCoefficient(s, i, j, r)) * r;
      pair_[k] = e.cast<float>();
      pair_j_[k++] = j;
      block += e * e.transpose();
    }
    precond_[i] = block.inverse().cast<float>();
  });

  // Backward Euler with moving walls: (I + dt·L + dt·W) v' = v* + dt·W v_wall.
  b_.assign(ps.v.begin(), ps.v.end());
  for (std::size_t i = 0; i < n; ++i) {
    if (s.IsFrozen(i)) {
      b_[i].setZero();
    } else {
      b_[i] += dt * wall_pull_[i];
    }
  }
  // Preconditioned conjugate gradients on the velocities, from v* (the velocity without viscosity).
  x_ = b_;
  r_.resize(n);
  z_.resize(n);
  p_.resize(n);
  q_.resize(n);
  apply(x_, q_);
  auto dot = [&](const std::vector<Vector3d>& a, const std::vector<Vector3d>& b) {
    return ParallelReduce("viscosity_dot", n, 0.0, [&](std::size_t i) { return a[i].dot(b[i]); },
                          [](double u, double w) { return u + w; });
  };
  ParallelFor("viscosity_residual", n, [&](std::size_t i) {
    r_[i] = b_[i] - q_[i];
    z_[i] = precond_[i].cast<double>() * r_[i];
    p_[i] = z_[i];
  });
  const double norm_b = std::sqrt(dot(b_, b_));
  double rz = dot(r_, z_);
  int iterations = 0;
  double residual = std::sqrt(dot(r_, r_));
  while (iterations < max_iterations_ && residual > tolerance_ * std::max(norm_b, 1e-30)) {
    apply(p_, q_);
    const double alpha = rz / dot(p_, q_);
    ParallelFor("viscosity_update", n, [&](std::size_t i) {
      x_[i] += alpha * p_[i];
      r_[i] -= alpha * q_[i];
      z_[i] = precond_[i].cast<double>() * r_[i];
    });
    const double rz_next = dot(r_, z_);
    const double beta = rz_next / rz;
    rz = rz_next;
    ParallelFor("viscosity_direction", n, [&](std::size_t i) { p_[i] = z_[i] + beta * p_[i]; });
    residual = std::sqrt(dot(r_, r_));
    ++iterations;
  }
  for (std::size_t i = 0; i < n; ++i) ps.v[i] = x_[i];
  s.viscosity_iterations = std::max(s.viscosity_iterations, iterations);
  s.viscosity_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace bleedsim::detail
