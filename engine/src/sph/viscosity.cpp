// Viscosity of eq. (4) in [UOF] (the Laplacian form of Müller et al. 2003, eq. 14) with a
// per-particle μ, explicit. The pair coefficient is the mean (μ_i + μ_j)/2, so the pair forces
// are equal and opposite and momentum is conserved. Against frozen scab a particle sees a
// no-slip solid with its own μ; against the skin and the domain's walls, a no-slip wall whose
// virtual particles extrapolate the velocity to the wall's (wall_tables.h, kViscNoSlip). The
// sum is scaled to be exact on the rest lattice (SimState::viscosity_correction).
#include "sph/stages.h"

#include "core/cpu.h"
#include "core/parallel.h"
#include "sph/pair_lanes.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>

namespace bleedsim::detail {
namespace {

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// The pair loop eight pairs at a time on the pairs' lengths, the last eight masked, in float lanes
// (the portable loop sums in double): Σ μ_ij (m/ρ_j) ∇²W_ij (v_j − v_i), ∇²W = lap·(h − |r|).
// velocity and weight are the rows of ViscosityUeda's velocity_ and weight_.
template <class Index>
__attribute__((target("avx2,fma"))) Eigen::Vector3f LaplacianPairsAvx2(const Index* j, std::size_t m, const float* len,
                                                                       const float* velocity, const float* weight,
                                                                       const Eigen::Vector4f& vi, float mu_i, float h,
                                                                       float lap) {
  const __m256 zero = _mm256_setzero_ps(), vh = _mm256_set1_ps(h), vlap = _mm256_set1_ps(lap);
  const __m256 vmu = _mm256_set1_ps(mu_i), half = _mm256_set1_ps(0.5f);
  const __m256 vi_a[3] = {_mm256_set1_ps(vi.x()), _mm256_set1_ps(vi.y()), _mm256_set1_ps(vi.z())};
  __m256 acc[3] = {zero, zero, zero};
  for (std::size_t c = 0; c < m; c += 8) {
    __m256i live;
    const __m256i idx = LoadLiveIndices(j, c, m, live);
    __m256 vj[3], w[3];
    LoadRows4(velocity, idx, vj);
    LoadRows4(weight, idx, w);  // m/ρ_j, μ_j m/ρ_j, frozen
    // μ_ij m/ρ_j: the mean viscosity's, or against scab the particle's own.
    const __m256 mean = _mm256_mul_ps(half, _mm256_add_ps(_mm256_mul_ps(vmu, w[0]), w[1]));
    const __m256 mu_w = _mm256_blendv_ps(mean, _mm256_mul_ps(vmu, w[0]), _mm256_cmp_ps(w[2], zero, _CMP_GT_OQ));
    // (A length rounded to float can exceed h by its last bit: no negative Laplacian.)
    const __m256 reach = _mm256_max_ps(zero, _mm256_sub_ps(vh, LoadLive(len, c, m, live)));
    const __m256 f = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_mul_ps(_mm256_mul_ps(mu_w, vlap), reach));
    for (int a = 0; a < 3; ++a) acc[a] = _mm256_fmadd_ps(f, _mm256_sub_ps(vj[a], vi_a[a]), acc[a]);
  }
  return {HorizontalSum(acc[0]), HorizontalSum(acc[1]), HorizontalSum(acc[2])};
}
#endif

}  // namespace

void ViscosityUeda::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  const float mu_max = ParallelReduce(
      "viscosity_max", n, 0.0f,
      [&](std::size_t i) { return s.IsFrozen(i) ? 0.0f : ps.mu[i]; },
      [](float a, float b) { return std::max(a, b); });
  if (mu_max > 0) {
    // Explicit viscous limit, dt ≤ 0.125 Δx² ρ0 / μ.
    s.stage_dt_limit = std::min(s.stage_dt_limit, 0.125 * s.spacing * s.spacing * s.rho0 / mu_max);
  }
  const bool lengths = s.PairLengthsCurrent();
  const double lap_scale = s.kernels.ViscLaplacian(0.0) / s.h;  // 45/(πh⁶)
  bool vector = false;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  vector = vector_kernels_ && lengths && CpuHasAvx2();
#endif
  velocity_.resize(vector ? n : 0);
  weight_.resize(vector ? n : 0);
  if (vector) {
    ParallelFor("viscosity_rows", n, [&](std::size_t i) {
      const double w = s.mass / ps.rho[i];
      velocity_[i] << ps.v[i].cast<float>(), 0.0f;
      weight_[i] << static_cast<float>(w), static_cast<float>(ps.mu[i] * w), s.IsFrozen(i) ? 1.0f : 0.0f, 0.0f;
    });
  }
  ParallelFor("viscosity", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) return;
    const double mu_i = ps.mu[i];
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    if (vector) {
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
      const auto nb = s.grid.Neighbors(i);
      nb.Visit([&](const auto* j) {
        const Eigen::Vector3f sum =
            LaplacianPairsAvx2(j, nb.size(), s.pair_length.data() + s.pair_offset[i], velocity_[0].data(),
                               weight_[0].data(), velocity_[i], ps.mu[i], static_cast<float>(s.h),
                               static_cast<float>(lap_scale));
        acc = sum.cast<double>();
      });
#endif
    } else if (lengths) {
      // The pairs' distances as the pressure stage left them: ∇²W = 45/(πh⁶)(h − |r|).
      std::size_t k = s.pair_offset[i];
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const double mu_ij = s.IsFrozen(j) ? mu_i : 0.5 * (mu_i + ps.mu[j]);
        // (A length rounded to float can exceed h by its last bit: no negative Laplacian.)
        const double reach = std::max(0.0, s.h - double(s.pair_length[k++]));
        acc += (mu_ij * s.mass / ps.rho[j] * lap_scale * reach) * (ps.v[j] - ps.v[i]);
      }
    } else {
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
        const double mu_ij = s.IsFrozen(j) ? mu_i : 0.5 * (mu_i + ps.mu[j]);
        acc += (mu_ij * s.mass / ps.rho[j] * s.kernels.ViscLaplacian(r.squaredNorm())) *
               (ps.v[j] - ps.v[i]);
      }
    }
    s.ForEachMovingBoundary(i, [&](double d, const Eigen::Vector3d&, const Eigen::Vector3d& v_wall) {
      acc -= mu_i * s.wall->Get(WallTables::kViscNoSlip, d) * (ps.v[i] - v_wall);
    });
    ps.a[i] += (s.viscosity_correction * acc / ps.rho[i]).cast<float>();
  });
}

}  // namespace bleedsim::detail
