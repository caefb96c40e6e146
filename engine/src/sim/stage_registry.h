// Stage registry: the pipeline a scene assembles, by stage name.
#pragma once

#include "sim/sim_state.h"

#include <memory>
#include <string>
#include <vector>

namespace bleedsim::detail {

/// @brief Names of the stages the scene needs, in step order.
std::vector<std::string> StageNamesFor(const Scene& scene);
/// @brief Creates a stage by name. @throw Error for an unknown name (never a silent fallback).
std::unique_ptr<Stage> CreateStage(const std::string& name, const SimState& s);

}  // namespace bleedsim::detail
