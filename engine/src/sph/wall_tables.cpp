// Tabulated kernel sums over a virtual lattice behind a planar skin (see wall_tables.h).
#include "sph/wall_tables.h"

#include <algorithm>
#include <cmath>

namespace bleedsim::detail {

double LatticeMass(const KernelsMueller2003& kernels, double spacing, double rho0) {
  const int n = static_cast<int>(std::ceil(kernels.H() / spacing)) + 1;
  double sum = 0.0;
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      for (int k = -n; k <= n; ++k) {
        const Eigen::Vector3d r(i * spacing, j * spacing, k * spacing);
        sum += kernels.Poly6(r.squaredNorm());
      }
    }
  }
  return rho0 / sum;
}

LatticeSums LatticeOperatorSums(const KernelsMueller2003& kernels, double spacing, double mass, double rho0) {
  const int n = static_cast<int>(std::ceil(kernels.H() / spacing)) + 1;
  double grad = 0.0, lap = 0.0;
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      for (int k = -n; k <= n; ++k) {
        const Eigen::Vector3d r(i * spacing, j * spacing, k * spacing);  // x_j − x_i
        const double r2 = r.squaredNorm();
        // ∇W_ij with respect to x_i is the spiky gradient of x_i − x_j = −r.
        grad += mass / rho0 * r.y() * kernels.SpikyGrad(-r, r2).y();
        lap += mass / rho0 * r.y() * r.y() * kernels.ViscLaplacian(r2);
      }
    }
  }
  return {grad, lap / 2.0};
}

WallTables::WallTables(const KernelsMueller2003& kernels, double spacing, double mass,
                       double rho0)
    : h_(kernels.H()), inv_step_(kSamples / kernels.H()) {
  for (auto& t : tables_) t.assign(kSamples + 2, 0.0);
  const int n = static_cast<int>(std::ceil(h_ / spacing)) + 1;
  constexpr int kOffsets = 4;  // lateral offsets averaged, per axis
  for (int s = 0; s <= kSamples; ++s) {
    const double d = s / inv_step_;
    std::array<double, kCount> acc{};
    for (int ox = 0; ox < kOffsets; ++ox) {
      for (int oz = 0; oz < kOffsets; ++oz) {
        for (int i = -n; i <= n; ++i) {
          for (int k = -n; k <= n; ++k) {
            for (int l = 0; l <= n; ++l) {
              // r = x_particle − x_virtual; the normal is +y, the wall at y = 0.
              const Eigen::Vector3d r((i + ox / double(kOffsets)) * spacing,
                                      d + (0.5 + l) * spacing,
                                      (k + oz / double(kOffsets)) * spacing);
              const double r2 = r.squaredNorm();
              if (r2 >= h_ * h_) continue;
              acc[kDensity] += mass * kernels.Poly6(r2);
              const double grad_n = mass * kernels.SpikyGrad(r, r2).y();
              acc[kSpikyGradNormal] += grad_n;
              acc[kSpikyGradNormalDepth] += grad_n * r.y();
              acc[kColorGradNormal] += mass / rho0 * kernels.Poly6Grad(r, r2).y();
              const double lap = mass / rho0 * kernels.ViscLaplacian(r2);
              acc[kViscLaplacian] += lap;
              const double d_b = (0.5 + l) * spacing;
              acc[kViscNoSlip] += lap * (1.0 + (d_b < 1.5 * d ? d_b / d : 1.5));
            }
          }
        }
      }
    }
    for (int q = 0; q < kCount; ++q) tables_[q][s] = acc[q] / (kOffsets * kOffsets);
  }
  for (auto& t : tables_) t[kSamples + 1] = t[kSamples];
}

}  // namespace bleedsim::detail
