// What the CPU the engine runs on can do, for the loops that have an AVX2 version.
#pragma once

namespace bleedsim::detail {

#if defined(__x86_64__) && defined(__GNUC__)
#define BLEEDSIM_HAVE_AVX2_LOOPS 1
/// @brief Whether this CPU has AVX2, FMA and POPCNT (asked once; every AVX2 CPU so far has the
/// others): the vector loops compiled for them may run; elsewhere their portable loops do.
inline bool CpuHasAvx2() {
  static const bool has =
      __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("popcnt");
  return has;
}
#endif

}  // namespace bleedsim::detail
