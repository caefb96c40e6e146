// The parts of a Simulation its translation units share (simulation.cpp, simulation_state.cpp).
#pragma once

#include <bleedsim/simulation.h>

#include "sph/stages.h"
#include "wounds/wound_stage.h"

#include <tbb/task_arena.h>

#include <functional>
#include <vector>

namespace bleedsim {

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
  long frame = 0;
  long total_steps = 0;
};

}  // namespace bleedsim
