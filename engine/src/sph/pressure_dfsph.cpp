// Divergence-free SPH of Bender & Koschier 2015/2017 ("Divergence-free SPH for incompressible
// and viscous fluids", TVCG 2017, algorithms 2 and 3): two pressure solvers on the velocities.
// At the start of a step the divergence-free solver makes Dρ/Dt vanish; once dt is known and every
// other force applied, the constant-density solver corrects the velocities until the predicted
// density ρ + dt·Dρ/Dt is within `target` of ρ0. Both use the factor α_i = ρ_i / (|Σ m∇W_ij|² +
// Σ |m∇W_ij|²), here folded into K_i = κ_i/ρ_i. Only compression is corrected: the free surface
// pulls nothing. The skin and walls enter through the virtual lattice's gradient sum.
// One pass over the pairs a step takes the density (MCG03 eq. 3, with the walls' share), each
// pair's m∇W_ij and distance (kept, in float, for the iterations and the explicit viscosity),
// the factors and the first divergence rates; the iterations then run on a float copy of the
// velocities.
#include "sph/stages.h"

#include "core/cpu.h"
#include "core/left_pack.h"
#include "core/parallel.h"
#include "sph/pair_lanes.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <type_traits>

namespace bleedsim::detail {

using Eigen::Vector3d;

namespace {

// What the factor pass sums over a particle's pairs.
struct FactorSums {
  Eigen::Vector3f grad = Eigen::Vector3f::Zero();  // Σ m∇W_ij
  float squares = 0.0f;                            // Σ |m∇W_ij|²
  float rate = 0.0f;                               // Σ (v_i − v_j)·m∇W_ij
  double kernel = 0.0;                             // Σ (h² − r²)³ (poly6 without its constant)
  Eigen::Vector3f still = Eigen::Vector3f::Zero(); // Σ m∇W_ij over the frozen neighbours
};

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// The factor pass's pair loop eight pairs at a time (open axes only: no minimum image), the last
// eight masked to the pairs there are or, without scab, taken as the list's last eight. The
// offsets are taken in double and rounded, as in the scalar loop, and written with the lengths
// where out_delta is given; the kernel sums are in float lanes (the scalar loop sums the
// density's in double). The pairs with moving neighbours are written from out_j/out_g[out_count]
// on, which it advances; with kAnyFrozen, a frozen neighbour's gradient goes to acc.still instead
// (frozen: the fourth lane of its velocity row, 1, which the rows' load brings with the rest).
template <bool kAnyFrozen, class Index>
__attribute__((target("avx2,fma,popcnt"))) std::size_t FactorPairsAvx2(
    const Index* j, std::size_t m, const double* x, const Vector3d& xi, const float* vf,
    const Eigen::Vector3f& vi, float h, float h2, float grad_scale, std::uint32_t* out_j, Eigen::Vector4f* out_g,
    std::size_t& out_count, float* out_len, float* const* out_delta, FactorSums& acc) {
  const __m256 vh = _mm256_set1_ps(h), vh2 = _mm256_set1_ps(h2), vscale = _mm256_set1_ps(grad_scale);
  const __m256 zero = _mm256_setzero_ps(), vhalf = _mm256_set1_ps(0.5f), vhalf3 = _mm256_set1_ps(1.5f);
  const __m256 vtiny = _mm256_set1_ps(1e-30f);
  const __m256 vix = _mm256_set1_ps(vi.x()), viy = _mm256_set1_ps(vi.y()), viz = _mm256_set1_ps(vi.z());
  __m256 sgx = zero, sgy = zero, sgz = zero, ssq = zero, srate = zero, skernel = zero;
  __m256 fgx = zero, fgy = zero, fgz = zero;
  alignas(32) std::uint32_t jj[8];
  for (std::size_t c = 0; c < m; c += 8) {
    // Without scab, a list's last partial eight is taken as its last eight pairs, whole: the
    // lanes before c are written again with the same values and left out of the sums (`fresh`).
    // The partial eight's lane-by-lane loads and stores had cost a quarter of the loop.
    std::size_t at = c;
    __m256i live, idx;
    __m256 fresh = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    if (!kAnyFrozen && c + 8 > m && m >= 8) {
      at = m - 8;
      live = _mm256_set1_epi32(-1);
      idx = LoadIndices(j + at);
      fresh = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
                                                     _mm256_set1_epi32(static_cast<int>(c - at) - 1)));
    } else {
      idx = LoadLiveIndices(j, c, m, live);
    }
    const std::size_t count = std::min<std::size_t>(m - at, 8);
    __m256 r[3], vj[4];
    OffsetsByRows(x, idx, xi, r);
    LoadRows4(vf, idx, vj);  // the velocities are four floats a row, the fourth the frozen mark
    const __m256 r2 = _mm256_fmadd_ps(r[0], r[0], _mm256_fmadd_ps(r[1], r[1], _mm256_mul_ps(r[2], r[2])));
    // (A lane past the list has no term.)
    const __m256 inside = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_cmp_ps(r2, vh2, _CMP_LT_OQ));
    const __m256 valid = _mm256_and_ps(inside, _mm256_cmp_ps(r2, zero, _CMP_GT_OQ));
    // 1/|r| from the reciprocal square root and one Newton step (within 3·10⁻⁷ of the quotient):
    // the square root and the division would queue eight pairs on the one divider. (A pair all
    // but coincident, |r| < 10⁻¹⁵ m, takes 1/|r| = 10¹⁵: finite, where rsqrt would give ∞.)
    const __m256 guess = _mm256_rsqrt_ps(_mm256_max_ps(r2, vtiny));
    const __m256 step = _mm256_mul_ps(vhalf, _mm256_mul_ps(r2, _mm256_mul_ps(guess, guess)));
    const __m256 inv = _mm256_mul_ps(guess, _mm256_sub_ps(vhalf3, step));
    const __m256 len = _mm256_min_ps(vh, _mm256_mul_ps(r2, inv));
    const __m256 q = _mm256_sub_ps(vh, len);
    const __m256 f = _mm256_and_ps(valid, _mm256_mul_ps(_mm256_mul_ps(vscale, _mm256_mul_ps(q, q)), inv));
    const __m256 g0 = _mm256_mul_ps(f, r[0]), g1 = _mm256_mul_ps(f, r[1]), g2 = _mm256_mul_ps(f, r[2]);
    // Beyond the support (float rounding at h) the pair has no term: its length reads h.
    StoreLive(out_len, at, m, _mm256_blendv_ps(_mm256_and_ps(_mm256_cmp_ps(r2, zero, _CMP_GT_OQ), vh), len, valid));
    if (out_delta) {
      for (int a = 0; a < 3; ++a) StoreLive(out_delta[a], at, m, r[a]);
    }
    __m128 rows[8];
    if constexpr (kAnyFrozen) {
      // The frozen lanes' gradients go to the still sum; the moving ones are packed (in order).
      // (A gather of the timers waited for its lanes a tenth of the loop's time.)
      const __m256 frozen = _mm256_cmp_ps(vj[3], vhalf, _CMP_GT_OQ);
      fgx = _mm256_add_ps(fgx, _mm256_and_ps(frozen, g0));
      fgy = _mm256_add_ps(fgy, _mm256_and_ps(frozen, g1));
      fgz = _mm256_add_ps(fgz, _mm256_and_ps(frozen, g2));
      const auto keep = static_cast<unsigned>(~_mm256_movemask_ps(frozen)) & ((1u << count) - 1u);
      if (out_count + 8 <= m) {
        // One permutation packs the kept lanes' indices and gradients; the eight whole stores
        // stay within the particle's pairs, and the next eight's overwrite what is past the kept.
        const __m256i perm = LeftPackLanes(keep);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out_j + out_count), _mm256_permutevar8x32_epi32(idx, perm));
        TransposeRows4(_mm256_permutevar8x32_ps(g0, perm), _mm256_permutevar8x32_ps(g1, perm),
                       _mm256_permutevar8x32_ps(g2, perm), rows);
        for (int l = 0; l < 8; ++l) _mm_storeu_ps(out_g[out_count + l].data(), rows[l]);
        out_count += static_cast<std::size_t>(__builtin_popcount(keep));
      } else {
        _mm256_store_si256(reinterpret_cast<__m256i*>(jj), idx);
        TransposeRows4(g0, g1, g2, rows);
        for (std::size_t l = 0; l < count; ++l) {
          out_j[out_count] = jj[l];
          _mm_storeu_ps(out_g[out_count].data(), rows[l]);
          out_count += keep >> l & 1;
        }
      }
    } else if (count == 8) {
      TransposeRows4(g0, g1, g2, rows);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out_j + at), idx);
      for (int l = 0; l < 8; ++l) _mm_storeu_ps(out_g[at + l].data(), rows[l]);
      out_count = at + 8;
    } else {
      TransposeRows4(g0, g1, g2, rows);
      for (std::size_t l = 0; l < count; ++l) {
        out_j[out_count] = j[c + l];
        _mm_storeu_ps(out_g[out_count++].data(), rows[l]);
      }
    }
    const __m256 s0 = _mm256_and_ps(fresh, g0), s1 = _mm256_and_ps(fresh, g1), s2 = _mm256_and_ps(fresh, g2);
    sgx = _mm256_add_ps(sgx, s0);
    sgy = _mm256_add_ps(sgy, s1);
    sgz = _mm256_add_ps(sgz, s2);
    ssq = _mm256_fmadd_ps(s0, s0, _mm256_fmadd_ps(s1, s1, _mm256_fmadd_ps(s2, s2, ssq)));
    srate = _mm256_fmadd_ps(_mm256_sub_ps(vix, vj[0]), s0,
                            _mm256_fmadd_ps(_mm256_sub_ps(viy, vj[1]), s1,
                                            _mm256_fmadd_ps(_mm256_sub_ps(viz, vj[2]), s2, srate)));
    const __m256 w = _mm256_and_ps(_mm256_and_ps(fresh, inside), _mm256_sub_ps(vh2, r2));
    skernel = _mm256_fmadd_ps(w, _mm256_mul_ps(w, w), skernel);
  }
  acc.grad += Eigen::Vector3f(HorizontalSum(sgx), HorizontalSum(sgy), HorizontalSum(sgz));
  acc.squares += HorizontalSum(ssq);
  acc.rate += HorizontalSum(srate);
  acc.kernel += HorizontalSum(skernel);
  acc.still += Eigen::Vector3f(HorizontalSum(fgx), HorizontalSum(fgy), HorizontalSum(fgz));
  return m;
}

// The solvers' pair loops two pairs a register (each pair four floats, the fourth 0) and four
// pairs an iteration in two sums: the portable loop's one sum waits on each add.
__attribute__((target("avx2"))) inline __m256 Rows2(const Eigen::Vector4f* rows, std::uint32_t a, std::uint32_t b) {
  return _mm256_set_m128(_mm_loadu_ps(rows[b].data()), _mm_loadu_ps(rows[a].data()));
}

// Σ_k (v_i − v_j)·g_k over the pairs k0 … k1 − 1.
__attribute__((target("avx2,fma"))) float RateSumAvx2(const Eigen::Vector4f* vf, const std::uint32_t* j,
                                                      const Eigen::Vector4f* g, std::size_t k0, std::size_t k1,
                                                      const Eigen::Vector4f& vi) {
  const __m128 vi4 = _mm_loadu_ps(vi.data());
  const __m256 vi8 = _mm256_set_m128(vi4, vi4);
  __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps();
  std::size_t k = k0;
  for (; k + 4 <= k1; k += 4) {
    const __m256 d0 = _mm256_sub_ps(vi8, Rows2(vf, j[k], j[k + 1]));
    const __m256 d1 = _mm256_sub_ps(vi8, Rows2(vf, j[k + 2], j[k + 3]));
    s0 = _mm256_fmadd_ps(d0, _mm256_loadu_ps(g[k].data()), s0);
    s1 = _mm256_fmadd_ps(d1, _mm256_loadu_ps(g[k + 2].data()), s1);
  }
  if (k + 2 <= k1) {
    s0 = _mm256_fmadd_ps(_mm256_sub_ps(vi8, Rows2(vf, j[k], j[k + 1])), _mm256_loadu_ps(g[k].data()), s0);
    k += 2;
  }
  const __m256 s = _mm256_add_ps(s0, s1);
  __m128 sum = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  if (k < k1) {
    sum = _mm_fmadd_ps(_mm_sub_ps(vi4, _mm_loadu_ps(vf[j[k]].data())), _mm_loadu_ps(g[k].data()), sum);
  }
  return HorizontalSum(sum);
}

// K_i + K_j for pairs k and k + 1, each over its four lanes.
__attribute__((target("avx2"))) inline __m256 Factors2(__m256 ki8, const float* kf, const std::uint32_t* j,
                                                      std::size_t k) {
  return _mm256_add_ps(ki8, _mm256_set_m128(_mm_set1_ps(kf[j[k + 1]]), _mm_set1_ps(kf[j[k]])));
}

// Σ_k (K_i + K_j) g_k over the pairs k0 … k1 − 1, four floats (the fourth 0).
__attribute__((target("avx2,fma"))) void PushSumAvx2(const float* kf, const std::uint32_t* j, const Eigen::Vector4f* g,
                                                     std::size_t k0, std::size_t k1, float ki, float* out) {
  const __m256 ki8 = _mm256_set1_ps(ki);
  __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps();
  std::size_t k = k0;
  for (; k + 4 <= k1; k += 4) {
    s0 = _mm256_fmadd_ps(Factors2(ki8, kf, j, k), _mm256_loadu_ps(g[k].data()), s0);
    s1 = _mm256_fmadd_ps(Factors2(ki8, kf, j, k + 2), _mm256_loadu_ps(g[k + 2].data()), s1);
  }
  if (k + 2 <= k1) {
    s0 = _mm256_fmadd_ps(Factors2(ki8, kf, j, k), _mm256_loadu_ps(g[k].data()), s0);
    k += 2;
  }
  const __m256 s = _mm256_add_ps(s0, s1);
  __m128 sum = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  if (k < k1) sum = _mm_fmadd_ps(_mm_set1_ps(ki + kf[j[k]]), _mm_loadu_ps(g[k].data()), sum);
  _mm_storeu_ps(out, sum);
}
#endif

}  // namespace

float PressureDfsph::DensityRate(const SimState& s, std::size_t i) const {
  // On the single-precision copy of the velocities that the solvers keep in step with ps.v.
  const Eigen::Vector4f vi = vf_[i];
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  if (vector_pairs_) {
    return vi.head<3>().dot(boundary_grad_[i]) +
           RateSumAvx2(vf_.data(), pair_j_.data(), pair_grad_.data(), s.pair_offset[i], pair_end_[i], vi);
  }
#endif
  Eigen::Vector4f sum = Eigen::Vector4f::Zero();
  for (std::size_t k = s.pair_offset[i], e = pair_end_[i]; k < e; ++k) {
    sum += (vi - vf_[pair_j_[k]]).cwiseProduct(pair_grad_[k]);
  }
  return vi.head<3>().dot(boundary_grad_[i]) + sum.sum();
}

void PressureDfsph::Correct(SimState& s, double dt) {
  auto& ps = s.ps;
  ParallelFor("dfsph_correct", s.MovingCount(), [&](std::size_t a) {
    const std::size_t i = s.MovingAt(a);
    const float ki = k_[i];
    Eigen::Vector4f dv = Eigen::Vector4f::Zero();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    if (vector_pairs_) {
      PushSumAvx2(k_.data(), pair_j_.data(), pair_grad_.data(), s.pair_offset[i], pair_end_[i], ki, dv.data());
    } else  // NOLINT(readability/braces): the portable loop below
#endif
    for (std::size_t k = s.pair_offset[i], e = pair_end_[i]; k < e; ++k) {
      dv += (ki + k_[pair_j_[k]]) * pair_grad_[k];
    }
    ps.v[i] -= dt * (ki * boundary_grad_[i] + dv.head<3>()).cast<double>();
    vf_[i] << ps.v[i].cast<float>(), 0.0f;
  });
}

void PressureDfsph::CopyVelocities(const SimState& s) {
  // Scab is at rest (the neighbours stage zeroes its velocity); its rows' fourth lane marks it
  // frozen for the factor pass (the solvers' pair loops multiply that lane by the gradients' 0).
  if (s.MovingCount() < s.ps.Size()) vf_.assign(s.ps.Size(), Eigen::Vector4f(0.0f, 0.0f, 0.0f, 1.0f));
  else vf_.resize(s.ps.Size());
  ParallelFor("dfsph_copy", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    vf_[i] << s.ps.v[i].cast<float>(), 0.0f;
  });
}

void PressureDfsph::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  // Each pair's m∇W_ij once a step (the solvers' iterations reuse it), the factors, and with them
  // the density rates that start the divergence-free solve.
  s.PreparePairLengths();
  const bool deltas = s.want_pair_delta;  // the pairs' offsets, where a later stage reads them
  pair_j_.resize(s.pair_offset[n]);
  pair_grad_.resize(s.pair_offset[n]);
  denominator_.resize(n);
  boundary_grad_.resize(n);
  pair_end_.resize(n);
  k_.assign(n, 0.0f);
  CopyVelocities(s);
  const double dt = s.dt;
  const double w0 = s.kernels.Poly6(0.0), poly6 = w0 / std::pow(s.h, 6);  // 315/(64πh⁹)
  const auto h = static_cast<float>(s.h), h2 = h * h;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const bool vector = vector_kernels_ && !s.grid.AnyPeriodic() && CpuHasAvx2();
  vector_pairs_ = vector_kernels_ && CpuHasAvx2();  // (the iterations read no positions)
#endif
  const auto grad_scale = static_cast<float>(s.mass * s.kernels.SpikyGradConstant());
  const bool any_frozen = s.MovingCount() < n;
  const double rate_sum = ParallelReduce(
      "dfsph_factor", s.MovingCount(), 0.0,
      [&](std::size_t a) {
        // Over the moving particles: scab has k_ = 0, no list, no pairs; its density stays.
        const std::size_t i = s.MovingAt(a);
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
        const Eigen::Vector3f vi = vf_[i].head<3>();
        const std::size_t k0 = s.pair_offset[i];
        std::size_t kept = 0;  // the moving neighbours' pairs, from k0
        FactorSums acc;
        acc.grad = boundary_grad_[i];
        acc.rate = vi.dot(boundary_grad_[i]);
        const auto nb = s.grid.Neighbors(i);
        nb.Visit([&](const auto* j) {
          std::size_t c = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
          if (vector) {
            // (Without scab, the kernel without the timers' gather.)
            float* const delta[3] = {deltas ? s.pair_delta[0].data() + k0 : nullptr,
                                     deltas ? s.pair_delta[1].data() + k0 : nullptr,
                                     deltas ? s.pair_delta[2].data() + k0 : nullptr};
            auto kernel = [&](auto frozen) {
              return FactorPairsAvx2<decltype(frozen)::value>(
                  j, nb.size(), ps.x[0].data(), ps.x[i], vf_[0].data(), vi, h, h2, grad_scale,
                  pair_j_.data() + k0, pair_grad_.data() + k0, kept, s.pair_length.data() + k0,
                  deltas ? delta : nullptr, acc);
            };
            c = any_frozen ? kernel(std::true_type{}) : kernel(std::false_type{});
          }
#endif
          for (; c < nb.size(); ++c) {
            const Vector3d rd = s.grid.Delta(ps.x[i], ps.x[j[c]]);
            const Eigen::Vector3f r = rd.cast<float>();
            const float r2 = r.squaredNorm();
            Eigen::Vector3f g = Eigen::Vector3f::Zero();
            float len = r2 > 0.0f ? h : 0.0f;  // beyond the support (rounding at h): no pair term
            if (r2 < h2) {
              const double w = s.h * s.h - rd.squaredNorm();
              acc.kernel += w * w * w;
              if (r2 > 0.0f) {
                len = std::sqrt(r2);
                g = (grad_scale * (h - len) * (h - len) / len) * r;
              }
            }
            s.pair_length[k0 + c] = len;
            if (deltas) {
              for (int axis = 0; axis < 3; ++axis) s.pair_delta[axis][k0 + c] = r[axis];
            }
            if (any_frozen && s.IsFrozen(j[c])) {
              acc.still += g;
            } else {
              pair_j_[k0 + kept] = j[c];
              pair_grad_[k0 + kept++] = Eigen::Vector4f(g.x(), g.y(), g.z(), 0.0f);
            }
            acc.grad += g;
            acc.squares += g.squaredNorm();
            acc.rate += (vi - vf_[j[c]].template head<3>()).dot(g);
          }
        });
        // Scab is at rest and its K is 0: in the solvers' iterations a frozen neighbour's pair acts
        // as the walls do, through v_i and K_i alone. Its gradient joins the walls' sum, and the
        // iterations visit the moving neighbours' pairs only (about half where blood runs over
        // scab).
        boundary_grad_[i] += acc.still;
        pair_end_[i] = k0 + kept;
        const Eigen::Vector3f sum = acc.grad;
        const float squares = acc.squares, rate = acc.rate;
        const double kernel_sum = w0 + poly6 * acc.kernel;
        ps.rho[i] = static_cast<float>(s.mass * kernel_sum + rho);
        denominator_[i] = std::max(double(sum.squaredNorm()) + squares, 1e-6 * s.rho0 * s.rho0 / (s.h * s.h));
        // ps.p keeps the last step's pressure: the constant-density solver starts from it.
        if (dt <= 0) return 0.0;
        const double positive = std::max(0.0f, rate);
        k_[i] = static_cast<float>(positive / (dt * denominator_[i]));
        return positive;
      },
      [](double a, double b) { return a + b; });
  // Divergence-free solver on the velocities the last step left (Bender & Koschier alg. 2).
  if (dt <= 0) return;
  // The solves' means are over the moving particles: scab counted as error-free would dilute
  // them (at 90 % scab to a tenth of the asked accuracy).
  const double count = std::max<double>(1.0, static_cast<double>(s.moving));
  double mean_rate = rate_sum / count;
  int iterations = 0;
  for (; iterations < max_iterations_; ++iterations) {
    if (iterations > 0) {
      // Over the moving particles only (the scab's k_ stays 0).
      mean_rate = ParallelReduce(
          "dfsph_divergence", s.MovingCount(), 0.0,
          [&](std::size_t a) {
            const std::size_t i = s.MovingAt(a);
            const double rate = std::max(0.0f, DensityRate(s, i));
            k_[i] = static_cast<float>(rate / (dt * denominator_[i]));
            return rate;
          },
          [](double a, double b) { return a + b; }) / count;
      if (mean_rate * dt / s.rho0 < divergence_target_) break;
    }
    Correct(s, dt);
  }
  s.pressure_iterations = std::max(s.pressure_iterations, iterations);
}

void PressureDfsph::SolveDensity(SimState& s, double dt) {
  auto& ps = s.ps;
  const auto t0 = std::chrono::steady_clock::now();
  CopyVelocities(s);  // integration and viscosity changed them
  // Warm start, as SPlisHSPlasH's DFSPH does it: half the last step's pressure, K_i = p_i/ρ_i²,
  // is applied first where the particle is predicted compressed (only there: nothing pulls, and a
  // pressure applied where none is needed would never be taken back), and the iterations add to
  // it; each particle's p is the sum of what this step applied (each iteration adds the K that
  // the one before applied). Halved, a pressure no longer needed dies out within a few steps.
  ParallelFor("dfsph_warm_start", s.MovingCount(), [&](std::size_t a) {
    const std::size_t i = s.MovingAt(a);
    const bool compressed = ps.rho[i] + dt * DensityRate(s, i) > s.rho0;
    k_[i] = compressed ? 0.5f * ps.p[i] / (ps.rho[i] * ps.rho[i]) : 0.0f;
    ps.p[i] = 0.0f;
  });
  Correct(s, dt);
  int iterations = 0;
  double error = 0.0;
  for (; iterations < max_iterations_; ++iterations) {
    error = ParallelReduce(
        "dfsph_density", s.MovingCount(), 0.0,
        [&](std::size_t a) {
          const std::size_t i = s.MovingAt(a);
          ps.p[i] += k_[i] * ps.rho[i] * ps.rho[i];  // p = κρ, κ = K·ρ
          const double excess = std::max(0.0, ps.rho[i] + dt * DensityRate(s, i) - s.rho0);
          const double k = excess / (dt * dt * denominator_[i]);
          k_[i] = static_cast<float>(k);
          return excess;
        },
        [](double a, double b) { return a + b; }) / std::max<double>(1.0, static_cast<double>(s.moving)) / s.rho0;
    if (error < target_ && iterations > 0) break;
    Correct(s, dt);
  }
  if (iterations == max_iterations_) {  // the last correction is not yet in p
    ParallelFor("dfsph_pressure", s.MovingCount(), [&](std::size_t a) {
      const std::size_t i = s.MovingAt(a);
      ps.p[i] += k_[i] * ps.rho[i] * ps.rho[i];
    });
  }
  s.pressure_iterations = std::max(s.pressure_iterations, iterations);
  s.pressure_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace bleedsim::detail
