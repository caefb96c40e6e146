// Time integration: the adaptive step of DESIGN §5 (CFL, force and stage limits, exact frame
// times), symplectic Euler, the skin's no-penetration guard and the domain's boundaries.
#include "sph/stages.h"

#include "core/parallel.h"
#include "sph/pair_lanes.h"

#include <bleedsim/errors.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <string>

namespace bleedsim::detail {
namespace {

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
// The CFL pass's choice of pairs, eight at a time: those particle i takes (a frozen neighbour, or
// a moving one of higher index: the lower index takes a moving pair) whose two speeds, times
// `margin`, could exceed `known`; most pairs (slow blood) fail it. `pair(c)` is called for each
// chosen one, c its place in the list. Returns the pairs looked at, the whole eights of m.
template <class Index, class Fn>
__attribute__((target("avx2"))) std::size_t CflPairsAvx2(const Index* j, std::size_t m, std::size_t i, float si,
                                                         float known, float margin, const float* speed,
                                                         const float* timer, float threshold, Fn&& pair) {
  const __m256 zero = _mm256_setzero_ps();
  const __m256 all_ps = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  const __m256 vsi = _mm256_set1_ps(si), vknown = _mm256_set1_ps(known), vmargin = _mm256_set1_ps(margin);
  const __m256 vthreshold = _mm256_set1_ps(threshold);
  const __m256i vi = _mm256_set1_epi32(static_cast<int>(i));
  std::size_t k = 0;
  for (; k + 8 <= m; k += 8) {
    const __m256i idx = LoadIndices(j + k);
    const __m256 sum = _mm256_mul_ps(_mm256_add_ps(vsi, _mm256_mask_i32gather_ps(zero, speed, idx, all_ps, 4)), vmargin);
    const __m256 fast = _mm256_cmp_ps(sum, vknown, _CMP_NLE_UQ);  // not ≤, as the portable test
    if (_mm256_movemask_ps(fast) == 0) continue;
    const __m256 frozen = _mm256_cmp_ps(_mm256_mask_i32gather_ps(zero, timer, idx, all_ps, 4), vthreshold, _CMP_GE_OQ);
    const __m256 after = _mm256_castsi256_ps(_mm256_cmpgt_epi32(idx, vi));
    auto chosen = static_cast<unsigned>(_mm256_movemask_ps(_mm256_and_ps(fast, _mm256_or_ps(frozen, after))));
    for (; chosen != 0; chosen &= chosen - 1) pair(k + static_cast<std::size_t>(__builtin_ctz(chosen)));
  }
  return k;
}
#endif

}  // namespace

void UpdateSkinContact(SimState& s, std::size_t i, bool project) {
  auto& ps = s.ps;
  const SkinSample q = i < s.skin_memo.size() ? s.skin->Query(ps.x[i], s.skin_memo[i]) : s.skin->Query(ps.x[i]);
  if (!q.near) {
    ps.side[i] = 0;
    ps.skin_d[i] = static_cast<float>(s.skin->Band());
    return;
  }
  double d;
  Eigen::Vector3d n;
  if (q.on_rim) {
    // Around an open sheet's edge the particle may change sides.
    ps.side[i] = q.distance >= 0 ? 1 : -1;
    d = std::abs(q.distance);
    n = q.normal;
  } else {
    if (s.skin->IsClosed()) ps.side[i] = 1;
    else if (ps.side[i] == 0) ps.side[i] = q.distance >= 0 ? 1 : -1;
    d = ps.side[i] * q.distance;
    n = ps.side[i] * q.normal;
  }
  if (project && d < s.min_skin_distance) {
    // Move the particle back out along the normal and take away its velocity into the skin.
    ps.x[i] += (s.min_skin_distance - d) * n;
    const double vn = ps.v[i].dot(n);
    if (vn < 0) ps.v[i] -= vn * n;
    d = s.min_skin_distance;
  }
  ps.skin_d[i] = static_cast<float>(d);
  ps.skin_n[i] = n.cast<float>();
}

void Integrate::Run(SimState& s) {
  auto& ps = s.ps;
  const std::size_t n = ps.Size();
  const Eigen::Vector3f g = s.scene.gravity.cast<float>();
  struct Extremes {
    double v2 = 0, a2 = 0;
  };
  const auto& dom = s.scene.domain;
  using CflSpeed = TimeParams::CflSpeed;
  const bool relative = s.scene.time.cfl_speed != CflSpeed::kAbsolute;
  const bool approach = s.scene.time.cfl_speed == CflSpeed::kApproach;
  const double max_dt = s.scene.time.max_dt;
  // Sliding along the skin at v changes the distance to it by at most v·SlideTurn (the sine of
  // its sharpest edge; with the approach speed, of its sharpest valley: over a ridge or a flat
  // face a sliding particle does not close on the skin).
  const double tangential_weight = s.skin ? s.skin->SlideTurn(approach) : 0.0;
  // DFSPH: the CFL takes the velocity that a step of the non-pressure acceleration leads to as
  // well as the present one, as SPlisHSPlasH does for its implicit solvers, instead of the force
  // limit 0.25·√(Δx/|a|), which counts adsorption's pull toward the skin that the skin's pressure
  // balances. The step looked ahead is the longest the other limits allow; every speed below is
  // linear in the velocities, so its largest over the step is at one of its two ends.
  const double ahead = implicit_pressure_ ? std::min(max_dt, s.stage_dt_limit) : 0.0;
  const float ahead_f = static_cast<float>(ahead);
  // A pair's relative speed is at most the sum of its two speeds (each the larger of the step's
  // two ends): once some pair is known to reach `closing`, a pair whose speeds sum to less cannot
  // raise the maximum and is passed over (most blood on the skin is slow). The margin covers the
  // float rounding of the sums.
  speed_.assign(n, 0.0f);
  float fastest_f = 0.0f;
  std::atomic<float> closing{0.0f};
  constexpr float kMargin = 1.0f + 1e-5f;
  // The pairs' first tests eight at a time (the same tests in float lanes: the same choice).
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
  const bool vector = vector_kernels_ && CpuHasAvx2();
#endif
  auto extremes = [&](bool against) {
    return ParallelReduce(
        "integrate_extremes", s.MovingCount(), Extremes{},
        [&](std::size_t k_moving) {
          const std::size_t i = s.MovingAt(k_moving);
          const double a2 = double((ps.a[i] + g).squaredNorm());
          const Eigen::Vector3d ends[2] = {ps.v[i], ps.v[i] + ahead * (ps.a[i] + g).cast<double>()};
          const double own2 = std::max(ends[0].squaredNorm(), ends[1].squaredNorm());
          if (!against) {
            speed_[i] = static_cast<float>(std::sqrt(own2));
            return Extremes{own2, a2};
          }
          // The speed the step must resolve: against each neighbour (a frozen one is at rest),
          // or only the speed at which the pair closes (Monaghan 1997's w_ij = v_ij·x̂_ij < 0)...
          const Eigen::Vector3f vi = ps.v[i].cast<float>();
          const Eigen::Vector3f ai = ahead_f * (ps.a[i] + g);
          float rel2 = 0.0f;
          const auto nb = s.grid.Neighbors(i);
          const float si = speed_[i];
          float known = closing.load(std::memory_order_relaxed);
          auto pair = [&](std::size_t j, bool frozen) {
            const Eigen::Vector3f dv = frozen ? vi : Eigen::Vector3f(vi - ps.v[j].cast<float>());
            const Eigen::Vector3f dv_ahead = dv + (frozen ? ai : Eigen::Vector3f(ai - ahead_f * (ps.a[j] + g)));
            if (!approach) {
              rel2 = std::max(rel2, std::max(dv.squaredNorm(), dv_ahead.squaredNorm()));
              return;
            }
            const Eigen::Vector3f r = s.grid.Delta(ps.x[i], ps.x[j]).cast<float>();
            const float w = std::min({0.0f, dv.dot(r), dv_ahead.dot(r)});
            rel2 = std::max(rel2, w * w / std::max(r.squaredNorm(), 1e-30f));
          };
          if ((si + fastest_f) * kMargin > known) nb.Visit([&](const auto* idx) {
            std::size_t k = 0;
#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
            if (vector) {
              k = CflPairsAvx2(idx, nb.size(), i, si, known, kMargin, speed_.data(), ps.timer.data(),
                               s.freeze_threshold, [&](std::size_t c) { pair(idx[c], s.IsFrozen(idx[c])); });
            }
#endif
            for (; k < nb.size(); ++k) {
              const std::size_t j = idx[k];
              // A pair of moving particles is in both lists, with the same speed both ways: the
              // lower index takes it. Frozen scab has no list of its own.
              const bool frozen = s.IsFrozen(j);
              if (j < i && !frozen) continue;
              if ((si + speed_[j]) * kMargin <= known) continue;
              pair(j, frozen);
            }
          });
          if (rel2 > known * known) {
            const float rel = std::sqrt(rel2);
            known = closing.load(std::memory_order_relaxed);
            while (rel > known && !closing.compare_exchange_weak(known, rel, std::memory_order_relaxed)) {
            }
          }
          double v2 = rel2;
          // ...and its own against the skin and the walls where it could reach their kernel
          // support within the largest step (skin_d is the band's width when farther). A boundary
          // at rest acts through the particle's distance to it, which the normal speed changes,
          // and sliding where the skin bends.
          const double own = std::sqrt(own2);
          const double reach = s.h + own * max_dt;
          if (s.skin && ps.side[i] == 0 && ps.skin_d[i] < reach) {
            v2 = std::max(v2, own2);  // farther than the band: no normal at hand
          } else if (s.skin && ps.skin_d[i] < reach) {
            for (const Eigen::Vector3d& vi_d : ends) {
              // skin_n points from the skin to the particle: a negative normal speed approaches.
              const double vn_signed = vi_d.dot(ps.skin_n[i].cast<double>());
              const double vt = std::sqrt(std::max(0.0, vi_d.squaredNorm() - vn_signed * vn_signed)) * tangential_weight;
              const double vn = approach ? std::max(0.0, -vn_signed) : std::abs(vn_signed);
              v2 = std::max(v2, std::max(vn * vn, vt * vt));
            }
          }
          for (int a = 0; a < 3 && s.any_wall; ++a) {
            if (dom.boundary[a] != AxisBoundary::kWall) continue;
            // The faces move along themselves only: the normal speed counts (toward the face).
            for (const Eigen::Vector3d& vi_d : ends) {
              const double va = vi_d[a];
              if (ps.x[i][a] - dom.min[a] < reach && (!approach || va < 0)) v2 = std::max(v2, va * va);
              if (dom.max[a] - ps.x[i][a] < reach && (!approach || va > 0)) v2 = std::max(v2, va * va);
            }
          }
          return Extremes{v2, a2};
        },
        [](Extremes a, Extremes b) {
          return Extremes{std::max(a.v2, b.v2), std::max(a.a2, b.a2)};
        });
  };
  // The particles' own speeds first. A relative speed is at most twice the fastest (the bound adds
  // the walls' own speed, though their faces move along themselves and only the normal speed is
  // counted against them): where even that leaves the CFL above the other limits (a dam break
  // at max_dt) the pass over the pairs would change nothing. With an equation of state the sound
  // speed dominates: where dropping the flow speed altogether would lengthen the step by less
  // than kRelativeGain, the own speeds set it too.
  constexpr double kRelativeGain = 1.1;
  Extremes ex = extremes(false);
  const double fastest = std::sqrt(ex.v2);
  fastest_f = static_cast<float>(fastest);
  if (relative && (implicit_pressure_ || s.sound_speed + fastest > kRelativeGain * s.sound_speed)) {
    const double bound = 2.0 * fastest + (s.any_wall ? dom.wall_velocity.norm() : 0.0);
    const double bound_signal = implicit_pressure_ ? bound : s.sound_speed + bound;
    double cap = std::min(max_dt, s.stage_dt_limit);
    if (ex.a2 > 0 && !implicit_pressure_) cap = std::min(cap, 0.25 * std::sqrt(s.spacing / std::sqrt(ex.a2)));
    if (bound_signal > 0 && s.scene.time.cfl * s.spacing / bound_signal < cap) ex = extremes(true);
  }

  // Step: CFL on the fastest particle (relative: against what it moves through) and the sound
  // speed, the force limit (with an equation of state), the stages' limits.
  double dt = s.scene.time.max_dt;
  // CFL: on the sound speed for an equation of state; on the flow alone for DFSPH.
  const double signal = implicit_pressure_ ? std::sqrt(ex.v2) : s.sound_speed + std::sqrt(ex.v2);
  if (signal > 0) dt = std::min(dt, s.scene.time.cfl * s.spacing / signal);
  if (ex.a2 > 0 && !implicit_pressure_) dt = std::min(dt, 0.25 * std::sqrt(s.spacing / std::sqrt(ex.a2)));
  dt = std::min(dt, s.stage_dt_limit);
  // Land exactly on the frame time; split the last stretch evenly rather than leave a sliver.
  const double remaining = s.t_limit - s.t;
  if (dt >= remaining) dt = remaining;
  else if (dt > 0.5 * remaining) dt = 0.5 * remaining;
  s.dt = dt;

  std::atomic<std::size_t> bad{std::numeric_limits<std::size_t>::max()};
  // Over the moving particles: scab is at rest (the neighbours stage zeroed its velocity; one
  // congealing in this step's hardening stops there).
  ParallelFor("integrate", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    ps.v[i] += dt * (ps.a[i] + g).cast<double>();
    if (!implicit_viscosity_ && !implicit_pressure_) ps.x[i] += dt * ps.v[i];
    if (!ps.x[i].allFinite() || !ps.v[i].allFinite()) {
      std::size_t cur = bad.load();
      while (i < cur && !bad.compare_exchange_weak(cur, i)) {
      }
    }
  });
  if (bad.load() != std::numeric_limits<std::size_t>::max()) {
    const std::size_t i = bad.load();
    throw DivergenceError(s.step, ps.id[i],
                          "diverged at step " + std::to_string(s.step) + " (t = " +
                              std::to_string(s.t) + " s): particle " + std::to_string(ps.id[i]) +
                              " has a NaN or infinite position or velocity");
  }

  if (implicit_viscosity_ || implicit_pressure_) {
    // Viscosity backward in time on the new velocities, the pressure that keeps the density,
    // then the move.
    if (implicit_viscosity_) implicit_viscosity_->Solve(s, dt);
    if (implicit_pressure_) implicit_pressure_->SolveDensity(s, dt);
    ParallelFor("integrate_move", s.MovingCount(), [&](std::size_t k) {
      const std::size_t i = s.MovingAt(k);
      ps.x[i] += dt * ps.v[i];
    });
  }

  // The pairs' offsets were the positions' before the move: the stages after it (hardening's
  // colour gradient) take the positions.
  s.pair_delta_step = -1;
  leaving_.assign(n, 0);
  // Creeping blood (most of the film on the skin) moves under a hundredth of a spacing a step:
  // its distance to the skin follows its move along the skin's normal, and the skin is asked
  // again every kSkinRequery-th step, staggered by id (the same steps after a restore). The
  // distance is 1-Lipschitz: between two asks it is off by at most twice the way crept,
  // 2·kSkinRequery/100 of a spacing, where the particle slides past a fold of the skin's mesh.
  constexpr long kSkinRequery = 8;
  const double creep = 0.01 * s.spacing;
  const float band = s.skin ? static_cast<float>(s.skin->Band()) : 0.0f;
  if (s.skin) s.skin_memo.resize(n);
  ParallelFor("integrate_boundary", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    const Eigen::Vector3d step_move = dt * ps.v[i];
    if (s.skin && ps.side[i] != 0 && ps.skin_d[i] < band && step_move.squaredNorm() < creep * creep &&
        (s.step + ps.id[i]) % kSkinRequery != 0) {
      const Eigen::Vector3d normal = ps.skin_n[i].cast<double>();
      double d = double(ps.skin_d[i]) + normal.dot(step_move);
      if (d < s.min_skin_distance) {
        ps.x[i] += (s.min_skin_distance - d) * normal;
        const double vn = ps.v[i].dot(normal);
        if (vn < 0) ps.v[i] -= vn * normal;
        d = s.min_skin_distance;
      }
      ps.skin_d[i] = static_cast<float>(d);
    } else if (s.skin) {
      UpdateSkinContact(s, i, true);
    }
    bool wrapped = false;
    for (int a = 0; a < 3; ++a) {
      double& x = ps.x[i][a];
      if (dom.boundary[a] == AxisBoundary::kWall) {
        // Walls keep particles half a spacing inside, like the skin, and stop outward motion.
        const double lo = dom.min[a] + s.min_skin_distance, hi = dom.max[a] - s.min_skin_distance;
        if (x < lo) {
          x = lo;
          ps.v[i][a] = std::max(ps.v[i][a], 0.0);
        } else if (x > hi) {
          x = hi;
          ps.v[i][a] = std::min(ps.v[i][a], 0.0);
        }
        continue;
      }
      if (x >= dom.min[a] && x <= dom.max[a]) continue;
      switch (dom.boundary[a]) {
        case AxisBoundary::kOpen: leaving_[i] = 1; break;
        case AxisBoundary::kWall:
          break;
        case AxisBoundary::kPeriodic: {
          const double len = dom.max[a] - dom.min[a];
          x = dom.min[a] + std::fmod(std::fmod(x - dom.min[a], len) + len, len);
          wrapped = true;
          break;
        }
      }
    }
    // Across the period the skin's distance is asked again: what creeping blood carries over
    // belongs to the other end of the domain.
    if (wrapped && s.skin) UpdateSkinContact(s, i, true);
  });
}

void NeighborSearch::Run(SimState& s) {
  const bool any_scab = s.freeze_threshold < std::numeric_limits<float>::infinity();
  if (s.step % kReorderInterval == 0) {
    // Keep memory order close to space order: all columns move together. Scab goes first (in
    // the same order): the grid keeps its cells between reorders while it lies still.
    s.grid.Sort(s.ps.x);
    if (any_scab) {
      order_ = s.grid.MortonOrder();
      std::stable_partition(order_.begin(), order_.end(), [&](std::uint32_t i) { return s.IsFrozen(i); });
      s.ps.Permute(order_);
    } else {
      s.ps.Permute(s.grid.MortonOrder());
    }
  }
  const std::size_t n = s.ps.Size();
  // The moving particles' indices and the frozen marks, only once something is frozen (a scene
  // without scab keeps neither).
  frozen_.clear();
  s.moving_index.clear();
  if (any_scab) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!s.IsFrozen(i)) s.moving_index.push_back(static_cast<std::uint32_t>(i));
      else s.ps.v[i].setZero();  // scab is at rest
    }
    if (s.moving_index.size() < n) {
      frozen_.assign(n, 1);
      for (const std::uint32_t i : s.moving_index) frozen_[i] = 0;
    } else {
      s.moving_index.clear();
    }
  }
  // (Everything frozen is an empty list too, with nothing moving.)
  s.all_moving = frozen_.empty();
  s.moving = s.MovingCount();
  // Surface tension's colour normals and the pressure stage's pair lengths are this step's only
  // once they have run on these lists (a restored state's step number is no proof).
  s.color_normals_step = -1;
  s.pair_length_step = -1;
  s.pair_delta_step = -1;
  // The scab ahead of the first moving particle (all of it since the last reorder, and what
  // congealed there since).
  const std::size_t settled = s.moving_index.empty() ? (frozen_.empty() ? 0 : n) : s.moving_index.front();
  s.grid.Build(s.ps.x, frozen_, settled);
  for (auto& a : s.ps.a) a.setZero();
  s.stage_dt_limit = std::numeric_limits<double>::infinity();
}

}  // namespace bleedsim::detail
