// Implicit viscosity of Weiler, Koschier, Brand & Bender 2018 ("A physically consistent implicit
// viscosity solver for SPH fluids"), eq. (12) with per-particle μ:
//   a_i = 2(d + 2) Σ_j (μ_ij m / (ρ_i ρ_j)) (v_ij · x_ij) / (|x_ij|² + 0.01h²) ∇W_ij,
// integrated backward: (I + dt·L) v' = v*, L the 3×3-block graph Laplacian of that sum (symmetric,
// positive semi-definite), solved matrix-free by conjugate gradients with a block-Jacobi
// preconditioner, warm-started from v* + dt·a, a the viscous acceleration of the last step. Frozen
// scab is a no-slip solid at rest; the skin and walls are no-slip by the explicit solver's wall
// table (kViscNoSlip), on the diagonal. Only the stiff part is solved backward: a pair of two
// moving particles whose μ are both far inside the explicit limit is taken forward on v* first
// (the split (I + dt·L_stiff)⁻¹(I − dt·L_soft), each factor a contraction), as fresh blood is
// where nothing is stiff; the iterations then visit the pairs with a stiff end alone.
#include "sph/stages.h"

#include "core/parallel.h"
#include "sph/pair_lanes.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

namespace bleedsim::detail {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector4d;

constexpr double kExplicitStiffness = 0.01;
constexpr std::uint32_t kNone = ~std::uint32_t{0};  // a row outside the iterations

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// What the preconditioner's pair loop reads of every particle, and its constants.
struct PreconditionInputs {
  const float* rho;
  const float* mu;
  const float* timer;
  const std::uint32_t* slot;
  const double* v;  // v*, three doubles a particle
  float threshold, h, eps;
  float mu_soft;  // the largest μ whose pairs go forward
};

// The preconditioner's pair loop eight pairs at a time (open axes only: no minimum image), with
// the pairs' lengths and offsets of this step; the last partial eight from a copy padded with
// empty pairs (length 0, index 0). The portable loop's terms in float lanes: each pair's dt·c_ij, its block
// c·x_ij·x_ijᵀ summed as six scalars into the frozen or the moving sums, and the moving pairs'
// √c·x_ij and unknowns packed into `pair` and `pair_j`. Returns how many it packed. For a soft
// particle i (`soft`), a pair with a soft moving neighbour goes forward instead: its
// c·x_ij(x_ij·(v_i − v_j)) is added to `forward`, and it is neither summed nor packed.
template <class Index>
__attribute__((target("avx2,fma"))) std::size_t PreconditionPairsAvx2(
    const Index* j, std::size_t m, const float* len, const float* const* delta, const PreconditionInputs& in,
    float mu_i, float base, bool soft, const Vector3d& vi, Eigen::Vector3f* pair, std::uint32_t* pair_j,
    std::array<double, 6>& frozen_sum, std::array<double, 6>& moving_sum, Vector3d& forward) {
  const __m256 zero = _mm256_setzero_ps();
  const __m256 all_ps = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  const __m256 vh = _mm256_set1_ps(in.h), veps = _mm256_set1_ps(in.eps), vthreshold = _mm256_set1_ps(in.threshold);
  const __m256 vmu_i = _mm256_set1_ps(mu_i), vbase = _mm256_set1_ps(base), vhalf = _mm256_set1_ps(0.5f);
  __m256 frozen[6] = {zero, zero, zero, zero, zero, zero}, moving[6] = {zero, zero, zero, zero, zero, zero};
  __m256 ahead[3] = {zero, zero, zero};
  const __m256 vmu_soft = _mm256_set1_ps(in.mu_soft);
  alignas(32) float e[3][8];
  std::size_t packed = 0;
  for (std::size_t k = 0; k < m; k += 8) {
    __m256i idx;
    __m256 l, r[3];
    LoadPairs(j, len, delta, k, m, idx, l, r);
    const __m256 r2 = _mm256_fmadd_ps(r[0], r[0], _mm256_fmadd_ps(r[1], r[1], _mm256_mul_ps(r[2], r[2])));
    // Within the support and apart (a padded lane has length 0).
    const __m256 valid = _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(l, vh, _CMP_LT_OQ), _mm256_cmp_ps(l, zero, _CMP_GT_OQ)),
                                       _mm256_cmp_ps(r2, zero, _CMP_GT_OQ));
    const __m256 is_frozen =
        _mm256_cmp_ps(_mm256_mask_i32gather_ps(zero, in.timer, idx, all_ps, 4), vthreshold, _CMP_GE_OQ);
    // μ_ij: a frozen neighbour takes particle i's own.
    const __m256 mu_j = _mm256_mask_i32gather_ps(zero, in.mu, idx, all_ps, 4);
    const __m256 mu_ij = _mm256_blendv_ps(_mm256_mul_ps(vhalf, _mm256_add_ps(vmu_i, mu_j)), vmu_i, is_frozen);
    const __m256 rho_j = _mm256_mask_i32gather_ps(zero, in.rho, idx, all_ps, 4);
    const __m256 q = _mm256_sub_ps(vh, l);
    const __m256 denominator = _mm256_mul_ps(_mm256_mul_ps(rho_j, l), _mm256_add_ps(r2, veps));
    const __m256 c = _mm256_and_ps(
        valid, _mm256_div_ps(_mm256_mul_ps(_mm256_mul_ps(vbase, mu_ij), _mm256_mul_ps(q, q)),
                             _mm256_blendv_ps(vh, denominator, valid)));
    // A soft particle's pairs with soft moving neighbours: forward, on v_i − v_j (rounded from
    // double, as the positions' offsets are).
    __m256 ahead_pair = zero;
    if (soft) {
      ahead_pair = _mm256_and_ps(_mm256_andnot_ps(is_frozen, valid), _mm256_cmp_ps(mu_j, vmu_soft, _CMP_LE_OQ));
      if (_mm256_movemask_ps(ahead_pair) != 0) {
        __m256 dv[3];
        OffsetsByRows(in.v, idx, vi, dv);
        const __m256 along = _mm256_fmadd_ps(r[0], dv[0], _mm256_fmadd_ps(r[1], dv[1], _mm256_mul_ps(r[2], dv[2])));
        const __m256 f = _mm256_and_ps(ahead_pair, _mm256_mul_ps(c, along));
        for (int a = 0; a < 3; ++a) ahead[a] = _mm256_fmadd_ps(f, r[a], ahead[a]);
      }
    }
    const __m256 c_frozen = _mm256_and_ps(c, is_frozen);
    const __m256 c_moving = _mm256_andnot_ps(ahead_pair, _mm256_andnot_ps(is_frozen, c));
    const __m256 rr[6] = {_mm256_mul_ps(r[0], r[0]), _mm256_mul_ps(r[0], r[1]), _mm256_mul_ps(r[0], r[2]),
                          _mm256_mul_ps(r[1], r[1]), _mm256_mul_ps(r[1], r[2]), _mm256_mul_ps(r[2], r[2])};
    for (int a = 0; a < 6; ++a) {
      frozen[a] = _mm256_fmadd_ps(c_frozen, rr[a], frozen[a]);
      moving[a] = _mm256_fmadd_ps(c_moving, rr[a], moving[a]);
    }
    // The moving pairs' √c·x_ij, packed in order.
    const __m256 packs = _mm256_andnot_ps(ahead_pair, _mm256_andnot_ps(is_frozen, valid));
    auto kept = static_cast<unsigned>(_mm256_movemask_ps(packs));
    if (kept == 0) continue;
    const __m256 root = _mm256_sqrt_ps(c_moving);
    for (int a = 0; a < 3; ++a) _mm256_store_ps(e[a], _mm256_mul_ps(root, r[a]));
    for (; kept != 0; kept &= kept - 1) {
      const int lane = __builtin_ctz(kept);
      pair[packed] = Eigen::Vector3f(e[0][lane], e[1][lane], e[2][lane]);
      pair_j[packed++] = in.slot[j[k + static_cast<std::size_t>(lane)]];
    }
  }
  for (int a = 0; a < 6; ++a) {
    frozen_sum[a] += HorizontalSum(frozen[a]);
    moving_sum[a] += HorizontalSum(moving[a]);
  }
  for (int a = 0; a < 3; ++a) forward[a] += HorizontalSum(ahead[a]);
  return packed;
}

// One pair's term of the iterations, e(e·(x_i − x_j)), in double lanes: x, y, z and the padding's 0.
__attribute__((target("avx2"))) inline __m256d ApplyTermAvx2(const Eigen::Vector3f& e, __m256d xi, const double* xj) {
  // Four floats from e on, the fourth (the next pair's, or the slack: any bits) set to 0.
  const __m256d ek = _mm256_blend_pd(_mm256_cvtps_pd(_mm_loadu_ps(e.data())), _mm256_setzero_pd(), 0b1000);
  const __m256d t = _mm256_mul_pd(ek, _mm256_sub_pd(xi, _mm256_loadu_pd(xj)));
  const __m256d halves = _mm256_add_pd(t, _mm256_permute_pd(t, 0b0101));  // x + y twice, z + 0 twice
  return _mm256_mul_pd(ek, _mm256_add_pd(halves, _mm256_permute2f128_pd(halves, halves, 1)));
}

// The iterations' pair sum Σ e(e·(x_i − x_j)) over `count` pairs, a pair a register, from the
// vector's rows of four doubles; the even and the odd pairs in two sums.
__attribute__((target("avx2"))) Vector4d ApplyPairsAvx2(const Eigen::Vector3f* e, const std::uint32_t* j,
                                                        std::size_t count, const Vector4d* x, std::size_t self) {
  const double* padded = x[0].data();
  const __m256d xi = _mm256_loadu_pd(padded + 4 * self);
  __m256d even = _mm256_setzero_pd(), odd = _mm256_setzero_pd();
  std::size_t k = 0;
  for (; k + 1 < count; k += 2) {
    even = _mm256_add_pd(even, ApplyTermAvx2(e[k], xi, padded + 4 * std::size_t{j[k]}));
    odd = _mm256_add_pd(odd, ApplyTermAvx2(e[k + 1], xi, padded + 4 * std::size_t{j[k + 1]}));
  }
  if (k < count) even = _mm256_add_pd(even, ApplyTermAvx2(e[k], xi, padded + 4 * std::size_t{j[k]}));
  Vector4d out;
  _mm256_storeu_pd(out.data(), _mm256_add_pd(even, odd));
  return out;
}
#endif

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
      "viscosity_max", s.MovingCount(), 0.0f, [&](std::size_t k) { return ps.mu[s.MovingAt(k)]; },
      [](float a, float b) { return std::max(a, b); });
  if (dt * mu_max / (s.rho0 * s.spacing * s.spacing) <= kExplicitStiffness) {
    b_.assign(ps.v.begin(), ps.v.end());
    ParallelFor("viscosity_forward", s.MovingCount(), [&](std::size_t k) {
      const std::size_t i = s.MovingAt(k);
      Vector3d pull;
      Vector3d lv = WallFriction(s, i, pull) * b_[i] - pull;
      for (const std::uint32_t j : s.grid.Neighbors(i)) {
        const Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
        const Vector3d vj = s.IsFrozen(j) ? Vector3d::Zero() : b_[j];
        lv += PairCoefficient(s, i, j, r) * r * r.dot(b_[i] - vj);
      }
      ps.v[i] = b_[i] - dt * lv;
      ps.viscous_a[i] = (-lv).cast<float>();  // where a backward solve takes over
    });
    s.viscosity_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return;
  }
  // The unknowns are the moving particles' velocities (the neighbours stage's list); frozen
  // scab is held at rest, through the diagonal blocks below.
  const std::size_t m = s.MovingCount();
  slot_.resize(n);
  stiff_.resize(m);
  forward_.resize(m);
  // A particle's pairs are explicit-stable at dt while its μ ≤ mu_soft (the forward step's bound).
  // (Compared in float, as the vector loop compares the neighbours': a pair is forward for both.)
  const auto mu_soft = static_cast<float>(kExplicitStiffness * s.rho0 * s.spacing * s.spacing / dt);
  for (std::size_t a = 0; a < m; ++a) {
    slot_[s.MovingAt(a)] = static_cast<std::uint32_t>(a);
    stiff_[a] = !forward_split_ || ps.mu[s.MovingAt(a)] > mu_soft;
  }
  // The pairs' dt·c_ij·x_ij (as √(dt·c)·x_ij, so the block is its outer product), stored once
  // per solve: every CG iteration reuses them.
  offset_.resize(m + 1);
  offset_[0] = 0;
  for (std::size_t a = 0; a < m; ++a) offset_[a + 1] = offset_[a] + s.grid.Neighbors(s.MovingAt(a)).size();
  pair_.resize(offset_[m] + 1);  // the vector loop reads a float past a particle's last pair
  pair_[offset_[m]].setZero();
  pair_j_.resize(offset_[m]);
  // Block-Jacobi: the inverse of each particle's 3×3 diagonal block; the wall's friction. A
  // frozen neighbour (at rest) adds to the diagonal block alone: its pairs (about half of them
  // where blood runs over scab) are summed into it once, and the iterations visit the moving
  // neighbours' pairs only, from offset_[a] to end_[a].
  wall_pull_.resize(m);
  precond_.resize(m);
  diagonal_.resize(m);
  end_.resize(m);
  // The pairs' lengths are the pressure stage's of this step, where it left them.
  const bool lengths = s.PairLengthsCurrent();
  // dt·c_ij = base_i · μ_ij (h − |r|)² / (ρ_j |r| (|r|² + 0.01h²)): PairCoefficient's terms with
  // those of particle i taken out of the pair loop, one division a pair.
  const double h = s.h, eps = 0.01 * s.h * s.h;
  const double coefficient = -10.0 * correction_ * s.mass * s.kernels.SpikyGradConstant() * dt;
  // Eight pairs at a time where the pairs' lengths are at hand and no axis wraps.
  bool vector = false;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  vector = vector_kernels_ && PairLanesUsable(s);
  const PreconditionInputs in{ps.rho.data(),
                              ps.mu.data(),
                              ps.timer.data(),
                              slot_.data(),
                              ps.v[0].data(),
                              s.freeze_threshold,
                              static_cast<float>(h),
                              static_cast<float>(eps),
                              mu_soft};
#endif
  ParallelFor("viscosity_precondition", m, [&](std::size_t a) {
    const std::size_t i = s.MovingAt(a);
    const double wall = WallFriction(s, i, wall_pull_[a]);
    // The blocks c·x_ij·x_ijᵀ are symmetric: their sums are kept as six scalars each, the frozen
    // pairs' and the moving ones', which stay in registers (as 3×3 matrices they went to memory,
    // each pair's sum waiting on the last's).
    std::array<double, 6> frozen_sum{}, moving_sum{};
    auto add = [](std::array<double, 6>& sum, double c, const Vector3d& r) {
      const Vector3d cr = c * r;
      sum[0] += cr.x() * r.x();
      sum[1] += cr.x() * r.y();
      sum[2] += cr.x() * r.z();
      sum[3] += cr.y() * r.y();
      sum[4] += cr.y() * r.z();
      sum[5] += cr.z() * r.z();
    };
    std::size_t k = offset_[a];
    const auto nb = s.grid.Neighbors(i);
    const float* len = lengths ? s.pair_length.data() + s.pair_offset[i] : nullptr;
    const double mu_i = ps.mu[i], base = coefficient / double(ps.rho[i]);
    // A soft particle's pairs with soft neighbours go forward, on v*, into forward_; it keeps
    // those with stiff ones.
    Vector3d forward = Vector3d::Zero();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
    if (vector) {
      nb.Visit([&](const auto* jj) {
        const std::size_t k0 = s.pair_offset[i];
        const float* const delta[3] = {s.pair_delta[0].data() + k0, s.pair_delta[1].data() + k0,
                                       s.pair_delta[2].data() + k0};
        k += PreconditionPairsAvx2(jj, nb.size(), len, delta, in, static_cast<float>(mu_i), static_cast<float>(base),
                                   !stiff_[a], ps.v[i], pair_.data() + k, pair_j_.data() + k, frozen_sum, moving_sum,
                                   forward);
      });
    }
#endif
    // The portable loop takes the pairs the vector loop has not: all of them, or none.
    const NeighborSpan rest = vector ? NeighborSpan(nullptr, nullptr, 0) : nb;
    for (const std::uint32_t j : rest) {
      const Vector3d r = s.grid.Delta(ps.x[i], ps.x[j]);
      const double r2 = r.squaredNorm();
      const double length = len ? double(*len++) : std::sqrt(r2);
      if (length >= h || r2 <= 0.0) continue;
      const bool frozen = s.IsFrozen(j);
      const double mu_ij = frozen ? mu_i : 0.5 * (mu_i + ps.mu[j]);
      const double q = h - length;
      const double c = base * mu_ij * q * q / (double(ps.rho[j]) * length * (r2 + eps));
      if (frozen) {
        add(frozen_sum, c, r);
        continue;
      }
      if (!stiff_[a] && !stiff_[slot_[j]]) {
        forward += c * r * r.dot(ps.v[i] - ps.v[j]);
        continue;
      }
      pair_[k] = (std::sqrt(c) * r).cast<float>();
      pair_j_[k++] = slot_[j];
      add(moving_sum, c, r);
    }
    forward_[a] = forward;
    end_[a] = k;
    auto matrix = [](const std::array<double, 6>& sum) {
      Matrix3d out;
      out << sum[0], sum[1], sum[2], sum[1], sum[3], sum[4], sum[2], sum[4], sum[5];
      return out;
    };
    const Matrix3d diagonal = Matrix3d::Identity() * (1.0 + dt * wall) + matrix(frozen_sum);
    diagonal_[a].setZero();
    diagonal_[a].topRows<3>() = diagonal;
    precond_[a].setZero();
    precond_[a].topRows<3>() = (matrix(moving_sum) + diagonal).inverse();
  });
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const bool vector_apply = vector_kernels_ && CpuHasAvx2();
#endif
  // The iterations' unknowns: the rows left with pairs and those their pairs reach (the pairs
  // are symmetric, so the two are one set; the second keeps it closed whatever the rounding).
  // Every other row is its diagonal block alone, solved at once below.
  unknown_.assign(m, kNone);
  for (std::size_t a = 0; a < m; ++a) {
    if (end_[a] == offset_[a]) continue;
    unknown_[a] = 0;
    for (std::size_t k = offset_[a]; k < end_[a]; ++k) unknown_[pair_j_[k]] = 0;
  }
  rows_.clear();
  for (std::size_t a = 0; a < m; ++a) {
    if (unknown_[a] == kNone) continue;
    unknown_[a] = static_cast<std::uint32_t>(rows_.size());
    rows_.push_back(static_cast<std::uint32_t>(a));
  }
  const std::size_t unknowns = rows_.size();
  ParallelFor("viscosity_renumber", unknowns, [&](std::size_t u) {
    const std::size_t a = rows_[u];
    for (std::size_t k = offset_[a]; k < end_[a]; ++k) pair_j_[k] = unknown_[pair_j_[k]];
  });
  // y = (I + dt·L) x on the unknowns, and x·y with it.
  auto apply = [&](const std::vector<Vector4d>& x, std::vector<Vector4d>& y) {
    return ParallelReduce(
        "viscosity_apply", unknowns, 0.0,
        [&](std::size_t u) {
          const std::size_t a = rows_[u];
          Vector4d sum = diagonal_[a] * x[u].head<3>();
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
          if (vector_apply) {
            sum += ApplyPairsAvx2(pair_.data() + offset_[a], pair_j_.data() + offset_[a], end_[a] - offset_[a],
                                  x.data(), u);
            y[u] = sum;
            return x[u].dot(sum);
          }
#endif
          for (std::size_t k = offset_[a]; k < end_[a]; ++k) {
            const Vector3d e = pair_[k].cast<double>();
            sum.head<3>() += e * e.dot((x[u] - x[pair_j_[k]]).head<3>());
          }
          y[u] = sum;
          return x[u].dot(sum);
        },
        [](double u, double w) { return u + w; });
  };

  // Backward Euler with moving walls: (I + dt·L + dt·W) v' = v* + dt·W v_wall, by
  // preconditioned conjugate gradients from v* (the velocity without viscosity).
  b_.resize(m);
  x_.resize(unknowns);
  r_.resize(unknowns);
  z_.resize(unknowns);
  p_.resize(unknowns);
  q_.resize(unknowns);
  // The residual's bound is on the whole right-hand side, the rows solved at once with it.
  const double bb = ParallelReduce(
      "viscosity_rhs", m, 0.0,
      [&](std::size_t a) {
        b_[a] = ps.v[s.MovingAt(a)] + dt * wall_pull_[a] - forward_[a];
        return b_[a].squaredNorm();
      },
      [](double u, double w) { return u + w; });
  ParallelFor("viscosity_start", unknowns, [&](std::size_t u) {
    // With the last step's viscous acceleration, which varies little from step to step (a
    // third fewer iterations in the default scene than from v* alone).
    const std::size_t a = rows_[u];
    x_[u] << b_[a] + dt * ps.viscous_a[s.MovingAt(a)].cast<double>(), 0.0;
  });
  apply(x_, q_);
  struct Dots {
    double rz = 0, rr = 0;
  };
  auto add = [](Dots u, const Dots& w) { return Dots{u.rz + w.rz, u.rr + w.rr}; };
  Dots d = ParallelReduce(
      "viscosity_residual", unknowns, Dots{},
      [&](std::size_t u) {
        const std::size_t a = rows_[u];
        r_[u] << b_[a] - q_[u].head<3>(), 0.0;
        z_[u] = precond_[a] * r_[u].head<3>();
        p_[u] = z_[u];
        return Dots{r_[u].dot(z_[u]), r_[u].squaredNorm()};
      },
      add);
  const double norm_b = std::sqrt(bb);
  double rz = d.rz;
  int iterations = 0;
  double residual = std::sqrt(d.rr);
  while (iterations < max_iterations_ && residual > tolerance_ * std::max(norm_b, 1e-30)) {
    const double alpha = rz / apply(p_, q_);
    d = ParallelReduce(
        "viscosity_update", unknowns, Dots{},
        [&](std::size_t u) {
          x_[u] += alpha * p_[u];
          r_[u] -= alpha * q_[u];
          z_[u] = precond_[rows_[u]] * r_[u].head<3>();
          return Dots{r_[u].dot(z_[u]), r_[u].squaredNorm()};
        },
        add);
    const double beta = d.rz / rz;
    rz = d.rz;
    ParallelFor("viscosity_direction", unknowns, [&](std::size_t u) {
      p_[u] = z_[u] + beta * p_[u];
    });
    residual = std::sqrt(d.rr);
    ++iterations;
  }
  ParallelFor("viscosity_result", m, [&](std::size_t a) {
    // A row outside the iterations: its diagonal block's solve (the walls' friction and the
    // frozen neighbours' blocks), whose inverse its preconditioner is, having no pairs.
    const Vector3d v = unknown_[a] == kNone ? Vector3d((precond_[a] * b_[a]).head<3>())
                                            : Vector3d(x_[unknown_[a]].head<3>());
    ps.viscous_a[s.MovingAt(a)] = ((v - b_[a]) / dt).cast<float>();
    ps.v[s.MovingAt(a)] = v;
  });
  s.viscosity_iterations = std::max(s.viscosity_iterations, iterations);
  s.viscosity_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace bleedsim::detail
