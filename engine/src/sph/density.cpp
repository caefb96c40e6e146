// Density by the poly6 kernel, eq. (3) of Müller, Charypar & Gross 2003, plus the skin's share.
#include "sph/stages.h"

#include "core/parallel.h"

namespace bleedsim::detail {

void DensityMueller2003::Run(SimState& s) {
  auto& ps = s.ps;
  const double w0 = s.kernels.Poly6(0.0);
  // Scab has no list; its density stays as it froze.
  ParallelFor("density", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    double sum = w0;
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      sum += s.kernels.Poly6(s.grid.Delta(ps.x[i], ps.x[j]).squaredNorm());
    }
    double rho = s.mass * sum;
    // The skin and walls continue the fluid as a lattice at rest (wall_tables.h).
    s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d&) {
      rho += s.wall->Get(WallTables::kDensity, d);
    });
    ps.rho[i] = static_cast<float>(rho);
  });
}

}  // namespace bleedsim::detail
