// Density by the poly6 kernel, eq. (3) of Müller, Charypar & Gross 2003, plus the skin's share.
#include "sph/stages.h"

#include "core/cpu.h"
#include "core/parallel.h"
#include "sph/pair_lanes.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <cmath>

namespace bleedsim::detail {
namespace {

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// The density's pair loop eight pairs at a time (open axes only: no minimum image), the last eight
// masked: Σ (h² − r²)³ in float lanes, on the offsets taken in double and rounded to float, which it
// writes with the lengths min(h, |r|) for the pressure and viscosity passes.
template <class Index>
__attribute__((target("avx2"))) float KernelPairsAvx2(const Index* j, std::size_t m, const double* x,
                                                      const Eigen::Vector3d& xi, float h, float* out_len,
                                                      float* const* out_delta) {
  const __m256 zero = _mm256_setzero_ps(), vh = _mm256_set1_ps(h), vh2 = _mm256_set1_ps(h * h);
  __m256 sum = zero;
  for (std::size_t c = 0; c < m; c += 8) {
    __m256i live;
    const __m256i idx = LoadLiveIndices(j, c, m, live);
    __m256 r[3];
    OffsetsByRows(x, idx, xi, r);
    for (int a = 0; a < 3; ++a) StoreLive(out_delta[a], c, m, r[a]);
    const __m256 r2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(r[0], r[0]), _mm256_mul_ps(r[1], r[1])),
                                    _mm256_mul_ps(r[2], r[2]));
    StoreLive(out_len, c, m, _mm256_min_ps(vh, _mm256_sqrt_ps(r2)));
    const __m256 inside = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_cmp_ps(r2, vh2, _CMP_LT_OQ));
    const __m256 w = _mm256_and_ps(inside, _mm256_sub_ps(vh2, r2));
    sum = _mm256_add_ps(sum, _mm256_mul_ps(w, _mm256_mul_ps(w, w)));
  }
  return HorizontalSum(sum);
}
#endif

}  // namespace

void DensityMueller2003::Run(SimState& s) {
  auto& ps = s.ps;
  const double w0 = s.kernels.Poly6(0.0);
  bool vector = false;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  vector = vector_kernels_ && !s.grid.AnyPeriodic() && CpuHasAvx2();
  // The pairs' offsets and lengths are kept (this step's) for the pressure force that follows.
  if (vector) s.PreparePairLengths(true);
  const auto h = static_cast<float>(s.h);
  const double poly6 = w0 / std::pow(s.h, 6);  // 315/(64πh⁹)
#endif
  // Scab has no list; its density stays as it froze.
  ParallelFor("density", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    double sum = w0;
    const auto nb = s.grid.Neighbors(i);
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    if (vector) {
      const std::size_t k0 = s.pair_offset[i];
      float* const delta[3] = {s.pair_delta[0].data() + k0, s.pair_delta[1].data() + k0, s.pair_delta[2].data() + k0};
      nb.Visit([&](const auto* j) {
        sum += poly6 * KernelPairsAvx2(j, nb.size(), ps.x[0].data(), ps.x[i], h, s.pair_length.data() + k0, delta);
      });
    }
#endif
    if (!vector) {
      for (const std::uint32_t j : nb) sum += s.kernels.Poly6(s.grid.Delta(ps.x[i], ps.x[j]).squaredNorm());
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
