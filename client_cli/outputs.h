// What `run` and `submit` both write: frame file names, wounds.json, the POV-Ray camera's focus.
#pragma once

#include <bleedsim/surface.h>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace bleedsim::cli {

/// @brief DIR/STEM_NNNN.EXT.
std::string FrameName(const std::string& dir, const char* stem, long frame, const char* ext);

/// @brief Writes DIR/wounds.json (the wounds with their projected paths) unless there are none.
void WriteWoundsJson(const std::string& dir, const nlohmann::json& wounds);

/// @brief The box POV-Ray frames frame: the points with 2 cm around; none: the skin's default.
CameraFocus FocusOn(const std::vector<Eigen::Vector3d>& points);

}  // namespace bleedsim::cli
