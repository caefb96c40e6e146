// Output files shared by `run` and `submit`.
#include "outputs.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace bleedsim::cli {

std::string FrameName(const std::string& dir, const char* stem, long frame, const char* ext) {
  char name[64];
  std::snprintf(name, sizeof(name), "%s_%04ld.%s", stem, frame, ext);
  return (std::filesystem::path(dir) / name).string();
}

void WriteWoundsJson(const std::string& dir, const nlohmann::json& wounds) {
  if (wounds.empty()) return;
  std::ofstream(std::filesystem::path(dir) / "wounds.json") << wounds.dump(1) << "\n";
}

CameraFocus FocusOn(const std::vector<Eigen::Vector3d>& points) {
  CameraFocus focus;
  if (points.empty()) return focus;
  Eigen::Vector3d lo = points.front(), hi = points.front();
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  focus.lo = lo - Eigen::Vector3d::Constant(0.02);
  focus.hi = hi + Eigen::Vector3d::Constant(0.02);
  return focus;
}

}  // namespace bleedsim::cli
