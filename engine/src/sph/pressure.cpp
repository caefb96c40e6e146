// Pressure: the equations of state of Müller et al. 2003 (p = k(ρ − ρ0), eq. 12) and of Becker &
// Teschner 2007 (Tait, p = B((ρ/ρ0)^7 − 1), eq. 6), and the symmetric pressure force with the
// spiky kernel (Monaghan 1992, eq. 3.3; kernel of Müller et al. 2003, eq. 21), with Monaghan's
// artificial viscosity.
#include "sph/stages.h"

#include "core/cpu.h"
#include "core/parallel.h"
#include "sph/pair_lanes.h"

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>

namespace bleedsim::detail {
namespace {

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// What the force's vector loop reads of every particle, and its constants in float.
struct ForceInputs {
  const double* x;            // positions, three doubles a row
  const float* v;             // velocities, four floats a row
  const float* p_over_rho2;   // p/ρ²
  const float* rho;
  float h, av, eps2, scale;   // scale: m·(−45/(πh⁶)), the spiky gradient's constant times the mass
};

// The force's pair loop eight pairs at a time (open axes only: no minimum image), the last eight
// masked to the pairs there are, its terms summed in float lanes (the portable loop sums in double:
// the same force within float rounding). The offsets are taken from the positions in double and
// rounded to float; they and the lengths are written to delta_out and len_out where these are
// given, as the portable loop writes them. Adds Σ f_ij r_ij to sum (the force is −sum).
template <class Index>
__attribute__((target("avx2,fma"))) void ForcePairsAvx2(const Index* j, std::size_t m, const ForceInputs& in,
                                                        const Eigen::Vector3d& xi, const Eigen::Vector4f& vi,
                                                        float pi_rho2, float rho_i, float* len_out,
                                                        float* const* delta_out, Eigen::Vector3d& sum) {
  const __m256 zero = _mm256_setzero_ps(), all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  const __m256 vh = _mm256_set1_ps(in.h), vav = _mm256_set1_ps(in.av), veps2 = _mm256_set1_ps(in.eps2);
  const __m256 vscale = _mm256_set1_ps(in.scale), vpi = _mm256_set1_ps(pi_rho2);
  const __m256 vrho = _mm256_set1_ps(rho_i), half = _mm256_set1_ps(0.5f);
  const __m256 vi_a[3] = {_mm256_set1_ps(vi.x()), _mm256_set1_ps(vi.y()), _mm256_set1_ps(vi.z())};
  const bool viscous = in.av > 0.0f;
  __m256 acc[3] = {zero, zero, zero};
  for (std::size_t c = 0; c < m; c += 8) {
    __m256i live;
    const __m256i idx = LoadLiveIndices(j, c, m, live);
    __m256 r[3];
    OffsetsByRows(in.x, idx, xi, r);
    __m256 vj[3], vr = zero;
    LoadRows4(in.v, idx, vj);
    for (int a = 0; a < 3; ++a) vr = _mm256_fmadd_ps(_mm256_sub_ps(vi_a[a], vj[a]), r[a], vr);
    const __m256 r2 = _mm256_fmadd_ps(r[0], r[0], _mm256_fmadd_ps(r[1], r[1], _mm256_mul_ps(r[2], r[2])));
    const __m256 len = _mm256_min_ps(vh, _mm256_sqrt_ps(r2));
    if (len_out) StoreLive(len_out, c, m, len);
    if (delta_out) {
      for (int a = 0; a < 3; ++a) StoreLive(delta_out[a], c, m, r[a]);
    }
    __m256 pair = _mm256_add_ps(vpi, _mm256_mask_i32gather_ps(zero, in.p_over_rho2, idx, all, 4));
    if (viscous) {
      // Artificial viscosity of the approaching pairs (vr < 0).
      const __m256 rho_j = _mm256_mask_i32gather_ps(zero, in.rho, idx, all, 4);
      const __m256 den = _mm256_mul_ps(_mm256_mul_ps(half, _mm256_add_ps(vrho, rho_j)), _mm256_add_ps(r2, veps2));
      const __m256 pi = _mm256_div_ps(_mm256_mul_ps(vav, _mm256_sub_ps(zero, vr)), den);
      pair = _mm256_add_ps(pair, _mm256_and_ps(_mm256_cmp_ps(vr, zero, _CMP_LT_OQ), pi));
    }
    const __m256 q = _mm256_sub_ps(vh, len);
    // A pair at one point (length 0) has no direction and no term; nor has a lane past the list.
    const __m256 on = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_cmp_ps(len, zero, _CMP_GT_OQ));
    const __m256 term = _mm256_mul_ps(_mm256_mul_ps(vscale, pair), _mm256_mul_ps(q, q));
    const __m256 f = _mm256_and_ps(on, _mm256_div_ps(term, len));
    for (int a = 0; a < 3; ++a) acc[a] = _mm256_fmadd_ps(f, r[a], acc[a]);
  }
  for (int a = 0; a < 3; ++a) sum[a] += HorizontalSum(acc[a]);
}
#endif

}  // namespace

// Negative pressures are clamped to zero: the free surface would otherwise pull particles into
// clumps (tensile instability); cohesion comes from surface tension and adsorption instead.
template <class Eos>
void EquationOfStatePressure::Force(SimState& s, Eos eos, double alpha) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  bool vector = false;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  vector = vector_kernels_ && n > 0 && !s.grid.AnyPeriodic() && CpuHasAvx2();
#endif
  p_over_rho2_.resize(n);
  v4_.resize(vector ? n : 0);
  ParallelFor("pressure_eos", n, [&](std::size_t i) {
    const double rho = ps.rho[i];
    const double p = std::max(0.0, eos(rho));
    ps.p[i] = static_cast<float>(p);
    p_over_rho2_[i] = static_cast<float>(p / (rho * rho));
    if (vector) v4_[i] << ps.v[i].cast<float>(), 0.0f;
  });
  const double av = alpha * s.sound_speed * s.spacing;
  const double eps2 = 0.01 * s.spacing * s.spacing;
  const bool lengths = s.want_pair_length, deltas = lengths && s.want_pair_delta;
  if (lengths) s.PreparePairLengths();
  const double h = s.h, spiky = s.kernels.SpikyGradConstant();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const ForceInputs in{vector ? ps.x[0].data() : nullptr,
                       vector ? v4_[0].data() : nullptr,
                       p_over_rho2_.data(),
                       ps.rho.data(),
                       static_cast<float>(h),
                       static_cast<float>(av),
                       static_cast<float>(eps2),
                       static_cast<float>(s.mass * spiky)};
#endif
  ParallelFor("pressure_force", n, [&](std::size_t i) {
    if (s.IsFrozen(i)) return;  // (the viscosity skips it too)
    const double pi_rho2 = p_over_rho2_[i];
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    const auto nb = s.grid.Neighbors(i);
    const std::size_t k0 = lengths ? s.pair_offset[i] : 0;
    nb.Visit([&](const auto* j) {
      std::size_t c = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
      if (vector) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        float* delta[3] = {nullptr, nullptr, nullptr};
        for (int a = 0; a < 3 && deltas; ++a) delta[a] = s.pair_delta[a].data() + k0;
        ForcePairsAvx2(j, nb.size(), in, ps.x[i], v4_[i], p_over_rho2_[i], ps.rho[i],
                       lengths ? s.pair_length.data() + k0 : nullptr, deltas ? delta : nullptr, sum);
        acc -= sum;
        c = nb.size();
      }
#endif
      for (; c < nb.size(); ++c) {
        const Eigen::Vector3d r = s.grid.Delta(ps.x[i], ps.x[j[c]]);
        const double r2 = r.squaredNorm();
        const double len = std::min(h, std::sqrt(r2));
        // The distance, for the explicit viscosity that follows.
        if (lengths) {
          if (deltas) {
            for (int a = 0; a < 3; ++a) s.pair_delta[a][k0 + c] = static_cast<float>(r[a]);
          }
          s.pair_length[k0 + c] = static_cast<float>(len);
        }
        double pair = pi_rho2 + p_over_rho2_[j[c]];
        // Artificial viscosity of approaching pairs, Monaghan 1992 eq. (4.1), as in Becker &
        // Teschner 2007 eq. (10): it damps the acoustic noise that blood's small viscosity cannot.
        const double vr = (ps.v[i] - ps.v[j[c]]).dot(r);
        if (vr < 0.0 && av > 0.0) pair += av * (-vr) / (0.5 * (ps.rho[i] + ps.rho[j[c]]) * (r2 + eps2));
        // Spiky gradient of MCG03 eq. (21), −45/(πh⁶)(h − |r|)² r/|r|, on the distance just taken.
        if (len > 0.0) acc -= (s.mass * pair * spiky * (h - len) * (h - len) / len) * r;
      }
    });
    // The boundaries' virtual lattice carries the particle's pressure plus the hydrostatic
    // pressure of its depth below it, p_b = p_i + ρ_i (−g·n)(d + d_b) (the wall pressure of
    // Adami, Hu & Adams 2012, for a wall at rest), never below zero: pushes along the normal.
    s.ForEachBoundary(i, [&](double d, const Eigen::Vector3d& normal) {
      const double grad = s.wall->Get(WallTables::kSpikyGradNormal, d);
      if (grad == 0.0) return;
      const double depth = s.wall->Get(WallTables::kSpikyGradNormalDepth, d) / grad;
      const double rho = ps.rho[i];
      const double p_b = std::max(0.0, ps.p[i] - rho * s.scene.gravity.dot(normal) * depth);
      acc -= (pi_rho2 + p_b / (rho * rho)) * grad * normal;
    });
    // Scaled so that a linear pressure field gives its gradient exactly on the rest lattice
    // (the bare sum gives 0.947 of it at h = 2 spacings: a hydrostatic column 6 % too deep in
    // pressure).
    ps.a[i] += (s.pressure_correction * acc).cast<float>();
  });
}

void PressureMueller2003::Run(SimState& s) {
  const double k = k_, rho0 = s.rho0;
  Force(s, [k, rho0](double rho) { return k * (rho - rho0); }, s.scene.fluid.artificial_viscosity);
}

void PressureTait::Run(SimState& s) {
  const double b = b_, rho0 = s.rho0;
  Force(s, [b, rho0](double rho) {
    const double r = rho / rho0;
    const double r2 = r * r;
    return b * (r2 * r2 * r2 * r - 1.0);
  }, s.scene.fluid.artificial_viscosity);
}

}  // namespace bleedsim::detail
