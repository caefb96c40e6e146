// Surface tension of Akinci, Akinci & Teschner 2013 ("Versatile surface tension and adhesion
// for SPH fluids"): a cohesion force with their spline kernel C (eq. 2) and a curvature force on
// the colour-field normals n_i = h Σ_j V_j ∇W_ij of Müller et al. 2003 (eq. 3–5), both
// symmetric, scaled by K_ij = 2ρ0/(ρ_i + ρ_j) (eq. 6, at most 2). Pair forces cancel, so momentum is kept.
// The coefficient γ comes from the physical σ through the calibration in stages.h. The force's pair
// loop runs eight pairs at a time in float lanes where the CPU has AVX2.
#include "sph/stages.h"

#include "core/cpu.h"
#include "core/parallel.h"
#include "sph/color_field.h"
#include "sph/pair_lanes.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <numbers>

namespace bleedsim::detail {
namespace {

// Cohesion spline of Akinci et al. 2013, eq. (2); c = 32/(πh⁹), h6 = h⁶/64.
double Cohesion(double r, double h, double c, double h6) {
  if (r >= h || r <= 0.0) return 0.0;
  const double t = (h - r) * (h - r) * (h - r) * r * r * r;
  return 2.0 * r > h ? c * t : c * (2.0 * t - h6);
}

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// What the force's pair loop needs of the particles and of the constants, in float.
struct TensionInputs {
  const float* rho;      // densities
  const float* normals;  // colour normals, xyz
  const float* timer;    // hardening timers (frozen at threshold and above)
  float threshold, h, c, h6, mass, gamma, rho0;
};

// The force's pair loop eight pairs at a time (open axes only: no minimum image), with the pairs'
// lengths and offsets of this step; the last partial eight from a copy padded with empty pairs
// (length 0, index 0). The terms are the portable loop's, in float lanes: the cohesion spline's
// two branches blended, a frozen neighbour's curvature term masked off.
template <class Index>
__attribute__((target("avx2,fma"))) Eigen::Vector3f TensionPairsAvx2(const Index* j, std::size_t m, const float* len,
                                                                     const float* const* delta, const TensionInputs& in,
                                                                     float rho_i, const Eigen::Vector3f& ni) {
  const __m256 zero = _mm256_setzero_ps();
  const __m256 all_ps = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  const __m256 vh = _mm256_set1_ps(in.h), vc = _mm256_set1_ps(in.c), vh6 = _mm256_set1_ps(in.h6);
  const __m256 vrho0 = _mm256_set1_ps(in.rho0), vrho_i = _mm256_set1_ps(rho_i);
  const __m256 vtwo_rho0 = _mm256_set1_ps(2.0f * in.rho0), vmass = _mm256_set1_ps(in.mass);
  const __m256 vgamma = _mm256_set1_ps(in.gamma), vthreshold = _mm256_set1_ps(in.threshold);
  const __m256 vtiny = _mm256_set1_ps(1e-12f), vtwo = _mm256_set1_ps(2.0f);
  const __m256 vn[3] = {_mm256_set1_ps(ni.x()), _mm256_set1_ps(ni.y()), _mm256_set1_ps(ni.z())};
  __m256 sum[3] = {zero, zero, zero};
  for (std::size_t k = 0; k < m; k += 8) {
    __m256i idx;
    __m256 l, r[3];
    LoadPairs(j, len, delta, k, m, idx, l, r);
    const __m256i idx3 = _mm256_add_epi32(idx, _mm256_add_epi32(idx, idx));
    const __m256 valid = _mm256_cmp_ps(l, vtiny, _CMP_GT_OQ);
    // K_ij = 2ρ0 / max(ρ_i + ρ_j, ρ0)
    const __m256 rho_j = _mm256_mask_i32gather_ps(zero, in.rho, idx, all_ps, 4);
    const __m256 k_ij = _mm256_div_ps(vtwo_rho0, _mm256_max_ps(_mm256_add_ps(vrho_i, rho_j), vrho0));
    // C(l): c(h − l)³l³ beyond h/2, c(2(h − l)³l³ − h⁶/64) within; 0 from h on.
    const __m256 q = _mm256_sub_ps(vh, l);
    const __m256 t = _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(q, q), q), _mm256_mul_ps(_mm256_mul_ps(l, l), l));
    const __m256 outer = _mm256_cmp_ps(_mm256_mul_ps(vtwo, l), vh, _CMP_GT_OQ);
    __m256 spline = _mm256_mul_ps(vc, _mm256_blendv_ps(_mm256_sub_ps(_mm256_mul_ps(vtwo, t), vh6), t, outer));
    spline = _mm256_and_ps(spline, _mm256_cmp_ps(l, vh, _CMP_LT_OQ));
    const __m256 cohesion = _mm256_div_ps(_mm256_mul_ps(vmass, spline), _mm256_blendv_ps(vh, l, valid));
    const __m256 moving = _mm256_cmp_ps(_mm256_mask_i32gather_ps(zero, in.timer, idx, all_ps, 4), vthreshold,
                                        _CMP_LT_OQ);
    const __m256 scale = _mm256_and_ps(valid, _mm256_mul_ps(vgamma, k_ij));
    for (int a = 0; a < 3; ++a) {
      const __m256i ia = _mm256_add_epi32(idx3, _mm256_set1_epi32(a));
      const __m256 nj = _mm256_mask_i32gather_ps(zero, in.normals, ia, all_ps, 4);
      const __m256 curvature = _mm256_and_ps(moving, _mm256_sub_ps(vn[a], nj));
      sum[a] = _mm256_fmadd_ps(scale, _mm256_fmadd_ps(cohesion, r[a], curvature), sum[a]);
    }
  }
  return -Eigen::Vector3f(HorizontalSum(sum[0]), HorizontalSum(sum[1]), HorizontalSum(sum[2]));
}
#endif

}  // namespace

void SurfaceTensionAkinci2013::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Capillary wave limit (Brackbill et al. 1992, eq. 61): dt ≤ sqrt(ρ Δx³ / (2π σ)).
  s.stage_dt_limit = std::min(
      s.stage_dt_limit, std::sqrt(s.rho0 * std::pow(s.spacing, 3) / (2.0 * std::numbers::pi * sigma_)));
  const double gamma = GammaFor(sigma_, s.rho0, s.spacing);
  const double c_coh = 32.0 / (std::numbers::pi * std::pow(s.h, 9));
  const double h6_coh = std::pow(s.h, 6) / 64.0;

  // Colour-field normals; the skin counts as blood in proportion to its wetting.
  normals_.resize(n);
  // Scab is solid: it has no list and no colour normal.
  ParallelFor("surface_tension_normals", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    normals_[i] = (s.h * ColorGradient(s, i, wetting_, vector_kernels_)).cast<float>();
  });
  s.color_normals = &normals_;
  s.color_normals_weight = wetting_;
  s.color_normals_step = s.step;

  // The pairs' lengths from the pressure stage where it made them this step (DFSPH always).
  const bool lengths = s.PairLengthsCurrent();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const bool vector = vector_kernels_ && PairLanesUsable(s);
  const TensionInputs in{ps.rho.data(),
                         n ? normals_[0].data() : nullptr,
                         ps.timer.data(),
                         s.freeze_threshold,
                         static_cast<float>(s.h),
                         static_cast<float>(c_coh),
                         static_cast<float>(h6_coh),
                         static_cast<float>(s.mass),
                         static_cast<float>(gamma),
                         static_cast<float>(s.rho0)};
#endif
  ParallelFor("surface_tension_force", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    const Eigen::Vector3d ni = normals_[i].cast<double>();
    const float* len_of = lengths ? s.pair_length.data() + s.pair_offset[i] : nullptr;
    const auto nb = s.grid.Neighbors(i);
    nb.Visit([&](const auto* jj) {
      std::size_t c = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
      if (vector) {
        const std::size_t k0 = s.pair_offset[i];
        const float* const delta[3] = {s.pair_delta[0].data() + k0, s.pair_delta[1].data() + k0,
                                       s.pair_delta[2].data() + k0};
        const Eigen::Vector3f lanes = TensionPairsAvx2(jj, nb.size(), len_of, delta, in, ps.rho[i], normals_[i]);
        acc = lanes.cast<double>();
        c = nb.size();
      }
#endif
      for (; c < nb.size(); ++c) {
        const std::size_t j = jj[c];
        const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
        const double len = len_of ? double(len_of[c]) : r.norm();
        if (len <= 1e-12) continue;
        // K_ij of eq. (6) doubles the force at the surface; capped there, so that sparse pairs
        // (spray) are not pulled harder than a surface.
        const double k_ij = 2.0 * s.rho0 / std::max(double(ps.rho[i]) + ps.rho[j], s.rho0);
        const Eigen::Vector3d cohesion = s.mass * Cohesion(len, s.h, c_coh, h6_coh) / len * r;
        // Scab is a solid: it holds fresh blood by cohesion (Akinci's adhesion to a boundary) but
        // has no free surface to straighten.
        if (s.IsFrozen(j)) {
          acc -= gamma * k_ij * cohesion;
          continue;
        }
        const Eigen::Vector3d curvature = ni - normals_[j].cast<double>();
        acc -= gamma * k_ij * (cohesion + curvature);
      }
    });
    ps.a[i] += acc.cast<float>();
  });
}

}  // namespace bleedsim::detail
