// A progress bar on a terminal, plain lines otherwise (CI logs).
#pragma once

#include <chrono>
#include <string>

namespace bleedsim::cli {

class Progress {
 public:
  /// @param total the amount of work, e.g. simulated seconds.
  explicit Progress(double total);
  /// @brief Shows `done` of total with a free-form detail text.
  void Update(double done, const std::string& detail);
  /// @brief Ends the bar's line.
  void Finish();

 private:
  double total_;
  bool tty_;
  int last_percent_ = -1;
  std::chrono::steady_clock::time_point last_line_{};
};

}  // namespace bleedsim::cli
