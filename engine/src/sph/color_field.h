// The colour field's gradient of Müller, Charypar & Gross 2003 (eq. 15), shared by the stages
// that need the free surface (surface tension, hardening's layers).
#pragma once

#include "sim/sim_state.h"
#include "sph/pair_lanes.h"

#include <algorithm>

namespace bleedsim::detail {

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
/// @brief Σ_j (m/max(ρ_j, ρ_min))(h² − r²)² r over a particle's m pairs eight at a time, from the
/// pairs' offsets by axis (`delta`, from its first pair), the last eight masked.
template <class Index>
__attribute__((target("avx2,fma"))) Eigen::Vector3f ColorSumAvx2(const Index* j, std::size_t m,
                                                                 const float* const* delta, const float* rho,
                                                                 float h2, float mass, float rho_min) {
  const __m256 zero = _mm256_setzero_ps(), vh2 = _mm256_set1_ps(h2), vmass = _mm256_set1_ps(mass);
  const __m256 vrho_min = _mm256_set1_ps(rho_min);
  __m256 sum[3] = {zero, zero, zero};
  for (std::size_t c = 0; c < m; c += 8) {
    __m256i live;
    const __m256i idx = LoadLiveIndices(j, c, m, live);
    __m256 r[3];
    for (int a = 0; a < 3; ++a) r[a] = LoadLive(delta[a], c, m, live);
    const __m256 r2 = _mm256_fmadd_ps(r[0], r[0], _mm256_fmadd_ps(r[1], r[1], _mm256_mul_ps(r[2], r[2])));
    const __m256 q = _mm256_sub_ps(vh2, r2);
    const __m256 inside = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_cmp_ps(q, zero, _CMP_GT_OQ));
    const __m256 rho_j = _mm256_max_ps(_mm256_i32gather_ps(rho, idx, 4), vrho_min);
    const __m256 w = _mm256_and_ps(inside, _mm256_mul_ps(_mm256_div_ps(vmass, rho_j), _mm256_mul_ps(q, q)));
    for (int a = 0; a < 3; ++a) sum[a] = _mm256_fmadd_ps(w, r[a], sum[a]);
  }
  return {HorizontalSum(sum[0]), HorizontalSum(sum[1]), HorizontalSum(sum[2])};
}
#endif

/// @brief ∇c_i = Σ_j (m/ρ_j) ∇W_poly6(x_i − x_j), with the boundaries (skin, walls) counted as
/// blood by `boundary_weight` (1: fully, 0: like air). Points into the blood; ~1/h on a surface.
/// A sparse neighbour (spray, a lone drop: ρ_j < ρ0/2) counts with the volume m/(ρ0/2), not
/// m/ρ_j, which would grow without bound as its support empties and fling it.
/// Where the pressure stage left this step's pair offsets, the sum runs on them in float (eight
/// pairs at a time where the CPU has AVX2 and `vector` allows it).
inline Eigen::Vector3d ColorGradient(const SimState& s, std::size_t i, double boundary_weight, bool vector = true) {
  const auto& ps = s.ps;
  Eigen::Vector3d grad = Eigen::Vector3d::Zero();
  const float rho_min = static_cast<float>(0.5 * s.rho0);
  if (s.PairDeltasCurrent()) {
    // Σ (m/ρ_j)(h² − r²)² r, times ∇W_poly6's constant −6·315/(64πh⁹) once.
    const std::size_t k0 = s.pair_offset[i];
    const float* dx = s.pair_delta[0].data() + k0;
    const float* dy = s.pair_delta[1].data() + k0;
    const float* dz = s.pair_delta[2].data() + k0;
    const auto h2 = static_cast<float>(s.h * s.h), mass = static_cast<float>(s.mass);
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    const auto nb = s.grid.Neighbors(i);
    bool lanes = false;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    if (vector && CpuHasAvx2()) {
      const float* const delta[3] = {dx, dy, dz};
      nb.Visit([&](const auto* j) { sum = ColorSumAvx2(j, nb.size(), delta, ps.rho.data(), h2, mass, rho_min); });
      lanes = true;
    }
#else
    (void)vector;
#endif
    if (!lanes) {
      std::size_t c = 0;
      for (const std::uint32_t j : nb) {
        const Eigen::Vector3f r(dx[c], dy[c], dz[c]);
        ++c;
        const float q = h2 - r.squaredNorm();
        if (q > 0.0f) sum += (mass / std::max(ps.rho[j], rho_min) * q * q) * r;
      }
    }
    grad = (-6.0 * s.kernels.Poly6Constant()) * sum.cast<double>();
  } else {
    for (const std::uint32_t j : s.grid.Neighbors(i)) {
      const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      grad += (s.mass / std::max(ps.rho[j], rho_min)) * s.kernels.Poly6Grad(r, r.squaredNorm());
    }
  }
  s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d& normal) {
    grad += boundary_weight * s.wall->Get(WallTables::kColorGradNormal, d) * normal;
  });
  return grad;
}

}  // namespace bleedsim::detail
