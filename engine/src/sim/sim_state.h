// The state one step works on: particles, skin, grid, constants and counters of a simulation.
#pragma once

#include "neighbors/hash_grid.h"
#include "sph/kernels.h"
#include "sph/wall_tables.h"

#include <bleedsim/particles.h>
#include <bleedsim/scene.h>
#include <bleedsim/skin.h>

#include <array>
#include <limits>
#include <memory>
#include <optional>

namespace bleedsim::detail {

struct SimState {
  SimState(const Scene& s, double h_in)
      : scene(s), kernels(h_in), grid(s.domain.min, s.domain.max, s.domain.boundary, h_in) {}

  const Scene& scene;
  ParticleStore ps;
  std::shared_ptr<const Skin> skin;      // nullptr without a skin
  /// @brief Per particle index, the skin field's corners its last query looked up (right for
  /// their own voxel whichever particle left them: a reorder only costs lookups).
  std::vector<SkinVoxelMemo> skin_memo;
  KernelsMueller2003 kernels;
  std::optional<WallTables> wall;        // set when there is a skin
  HashGrid grid;

  double spacing = 0.0;                  // m
  double h = 0.0;                        // support radius, m
  double mass = 0.0;                     // kg per particle
  double rho0 = 0.0;                     // kg/m³
  double sound_speed = 0.0;              // m/s
  double min_skin_distance = 0.0;        // particles keep at least this far from the skin, m
  // Factors that make the symmetric pressure force and the Laplacian of [MCG03]'s viscosity exact
  // on the rest lattice (for a linear pressure and a quadratic velocity), as LatticeMass makes
  // the density exact there (see LatticeCorrections in wall_tables.h).
  double pressure_correction = 1.0;
  double viscosity_correction = 1.0;

  double t = 0.0;                        // s
  double dt = 0.0;                       // s, of the step being taken
  double t_limit = 0.0;                  // the step must not pass this time
  long step = 0;
  double stage_dt_limit = std::numeric_limits<double>::infinity();  // stages may lower it

  int viscosity_iterations = 0;          // most CG iterations of a step in this frame (implicit)
  double viscosity_seconds = 0.0;        // implicit viscosity's solve time in this frame, s
  int pressure_iterations = 0;           // most DFSPH iterations of a solve in this frame
  double pressure_seconds = 0.0;         // DFSPH density solve time (inside integrate), s

  // |x_i − x_j| of every pair (at most h) in the order of the grid's lists, particle i's from
  // pair_offset[i], valid in the step pair_length_step only, and x_i − x_j itself in float by
  // axis (pair_delta), valid in the step pair_delta_step only. The pressure stage fills them
  // (the lengths: DFSPH always, the equations of state where want_pair_length; the offsets where
  // want_pair_delta too); the explicit viscosity reads the lengths, surface tension, the colour
  // gradient and the implicit viscosity's AVX2 loops the offsets.
  std::vector<std::size_t> pair_offset;
  // Surface tension's colour-field normals h·∇c of this step (at the positions before the move),
  // with the weight they gave the skin and walls: hardening takes them where its weight (1) is
  // the same, instead of summing the gradient again. Valid in the step color_normals_step only.
  const std::vector<Eigen::Vector3f>* color_normals = nullptr;
  double color_normals_weight = -1.0;
  long color_normals_step = -1;
  std::vector<float> pair_length;
  std::array<std::vector<float>, 3> pair_delta;
  long pair_length_step = -1;
  long pair_delta_step = -1;
  bool want_pair_length = false;
  bool want_pair_delta = true;  // a simulation turns it off where no stage reads them

  /// @brief Whether pair_length holds this step's lengths, in the order of its lists.
  bool PairLengthsCurrent() const { return pair_length_step == step && pair_offset.size() == ps.Size() + 1; }
  /// @brief Whether pair_delta holds this step's offsets, in the order of its lists.
  bool PairDeltasCurrent() const { return pair_delta_step == step && PairLengthsCurrent(); }
  /// @brief Sizes pair_offset, pair_length and pair_delta for this step's lists and marks them
  /// current.
  void PreparePairLengths() {
    const std::size_t n = ps.Size();
    pair_offset.resize(n + 1);
    pair_offset[0] = 0;
    for (std::size_t i = 0; i < n; ++i) pair_offset[i + 1] = pair_offset[i] + grid.Neighbors(i).size();
    pair_length.resize(pair_offset[n]);
    for (auto& axis : pair_delta) axis.resize(want_pair_delta ? pair_offset[n] : 0);
    pair_length_step = step;
    pair_delta_step = want_pair_delta ? step : -1;  // (the pressure stage fills them in this step)
  }

  std::size_t emitted = 0;
  std::size_t removed = 0;
  double bled_volume = 0.0;
  std::uint32_t next_id = 0;

  /// @brief Calls fn(d, n) for every boundary within the kernel radius of particle i: the skin
  /// (d from the particle's side) and the domain's wall faces; n points toward the particle.
  template <class Fn>
  void ForEachBoundary(std::size_t i, Fn&& fn) const {
    ForEachMovingBoundary(i, [&](double d, const Eigen::Vector3d& n, const Eigen::Vector3d&) { fn(d, n); });
  }
  /// @brief As ForEachBoundary, with the boundary's velocity: fn(d, n, v). The skin is at rest;
  /// the wall faces at the domain's upper corner move along themselves at /domain/wall_velocity.
  template <class Fn>
  void ForEachMovingBoundary(std::size_t i, Fn&& fn) const {
    if (skin && ps.side[i] != 0 && ps.skin_d[i] < h) {
      fn(static_cast<double>(ps.skin_d[i]), Eigen::Vector3d(ps.skin_n[i].cast<double>()),
         Eigen::Vector3d::Zero());
    }
    if (!any_wall) return;
    for (int a = 0; a < 3; ++a) {
      if (scene.domain.boundary[a] != AxisBoundary::kWall) continue;
      const double lo = ps.x[i][a] - scene.domain.min[a], hi = scene.domain.max[a] - ps.x[i][a];
      if (lo < h) fn(lo, Eigen::Vector3d(Eigen::Vector3d::Unit(a)), Eigen::Vector3d::Zero());
      if (hi < h) {
        Eigen::Vector3d v = scene.domain.wall_velocity;
        v[a] = 0.0;
        fn(hi, Eigen::Vector3d(-Eigen::Vector3d::Unit(a)), v);
      }
    }
  }
  bool any_wall = false;                 // some domain axis is a wall

  /// @brief Whether particle i no longer moves (congealed scab, when freezing is on).
  bool IsFrozen(std::size_t i) const {
    return freeze_threshold < std::numeric_limits<float>::infinity() &&
           ps.timer[i] >= freeze_threshold;
  }
  float freeze_threshold = std::numeric_limits<float>::infinity();
  std::size_t moving = 0;  // particles not frozen in this step (the neighbours stage counts them)
  /// @brief The moving particles' indices when some are frozen, set by the neighbours stage for
  /// the stages' passes over them; with none frozen, all_moving and the list is empty.
  std::vector<std::uint32_t> moving_index;
  bool all_moving = true;
  /// @brief The number of moving particles and the k-th of them (k < MovingCount()).
  std::size_t MovingCount() const { return all_moving ? ps.Size() : moving_index.size(); }
  std::size_t MovingAt(std::size_t k) const { return all_moving ? k : moving_index[k]; }
};

/// @brief One stage of the step pipeline (DESIGN §2). Stages are created by name from the scene
/// in stage_registry.cpp; a stage the scene does not need is never created.
class Stage {
 public:
  virtual ~Stage() = default;
  /// @brief The stage's name in stats (`neighbors`, `density`, ...).
  virtual const char* Name() const = 0;
  virtual void Run(SimState& s) = 0;
};

}  // namespace bleedsim::detail
