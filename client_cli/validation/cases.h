// The cases' runners, one per case (validation.h lists them), and what they share.
#pragma once

#include "validation/validation.h"

#include <chrono>

namespace bleedsim::validation {

/// @brief Wall clock since construction.
class Timer {
 public:
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

Row RunHydrostatic(int n, bool quick);
Row RunPoiseuille(int n, bool quick);
Row RunCouette(int n, bool quick);
Row RunSpreading(int n, bool quick);
Row RunAdsorption(int n, bool quick);
Row RunHardening(int n, bool quick);

}  // namespace bleedsim::validation
