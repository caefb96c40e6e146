// Progress display for long commands.
#include "progress.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

namespace bleedsim::cli {

Progress::Progress(double total) : total_(total), tty_(isatty(STDERR_FILENO) != 0) {}

void Progress::Update(double done, const std::string& detail) {
  const double f = total_ > 0 ? std::clamp(done / total_, 0.0, 1.0) : 1.0;
  const int percent = static_cast<int>(f * 100.0);
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(f * kWidth);
    std::fprintf(stderr, "\r[%s%s] %3d%% %s\033[K", std::string(filled, '#').c_str(),
                 std::string(kWidth - filled, '.').c_str(), percent, detail.c_str());
    std::fflush(stderr);
  } else {
    // Plain lines, at most one per 5 s (and the last), so logs stay short but alive.
    const auto now = std::chrono::steady_clock::now();
    if (last_line_ == std::chrono::steady_clock::time_point{} || now - last_line_ >= std::chrono::seconds(5) ||
        percent == 100) {
      std::fprintf(stderr, "%3d%% %s\n", percent, detail.c_str());
      last_line_ = now;
    }
  }
  last_percent_ = percent;
}

void Progress::Finish() {
  if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace bleedsim::cli
