// The parts of a Simulation its translation units share (simulation.cpp, simulation_state.cpp).
#pragma once

#include <bleedsim/simulation.h>

#include "sph/stages.h"
#include "wounds/wound_stage.h"

#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <functional>
#include <vector>

namespace bleedsim {
namespace detail {

/// @brief What a frame's surface is built from, copied at the frame time, so that the next
/// frame can step while it is built (SetSurfaceOverlap).
struct SurfaceInput {
  std::vector<Eigen::Vector3d> x;
  std::vector<float> hardening;      // empty without the hardening stage
  std::vector<std::uint8_t> still;   // empty: nothing freezes in this scene
  SurfaceOptions options;
  const Skin* skin = nullptr;
  long frame = 0;
};

}  // namespace detail

struct Simulation::Impl {
  explicit Impl(int threads)
      : arena(threads > 0 ? threads : tbb::task_arena::automatic) {}
  Scene scene;
  tbb::task_arena arena;
  std::function<bool()> interrupted;
  std::vector<double> stage_seconds;  // of the current frame, per stage
  detail::Integrate* integrate = nullptr;
  detail::WoundsStage* wounds = nullptr;
  int viscosity_index = -1, integrate_index = -1, pressure_index = -1;
  SurfaceMesh surface;
  SurfaceFieldCache surface_cache;  // the last frame's bricks: scab's are not evaluated again
  bool surface_wanted = true;
  long surface_frame = 0;           // the frame `surface` is of
  double surface_seconds = 0.0;     // the wall time its build took
  bool surface_overlap = false;
  bool surface_building = false;    // a task builds surface_input's mesh into surface_built
  tbb::task_group surface_task;
  detail::SurfaceInput surface_input;
  SurfaceMesh surface_built;
  double surface_built_seconds = 0.0;
  long frame = 0;
  long total_steps = 0;
};

}  // namespace bleedsim
