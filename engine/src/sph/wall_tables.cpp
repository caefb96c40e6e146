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
              acc[kSpikyGradNormal] += mass * kernels.SpikyGrad(r, r2).y();
              acc[kColorGradNormal] += mass / rho0 * kernels.Poly6Grad(r, r2).y();
              acc[kViscLaplacian] += mass / rho0 * kernels.ViscLaplacian(r2);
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
