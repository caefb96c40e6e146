// For each 8-bit mask, the permutation of eight 32-bit lanes that packs the set lanes to the left
// (in order): the vector loops' way of keeping some of eight lanes with one permute.
#pragma once

#include <array>
#include <cstdint>

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
#include <immintrin.h>
#endif

namespace bleedsim::detail {

struct LeftPack {
  std::array<std::array<std::int32_t, 8>, 256> lanes{};
  constexpr LeftPack() {
    for (int m = 0; m < 256; ++m) {
      int k = 0;
      for (int b = 0; b < 8; ++b) {
        if (m & (1 << b)) lanes[m][k++] = b;
      }
    }
  }
};
inline constexpr LeftPack kLeftPack;

#ifdef BLEEDSIM_HAVE_AVX2_LOOPS
/// @brief The permutation for `mask` in a register, for _mm256_permutevar8x32_epi32/_ps: lane k of
/// the result is the k-th set lane of the input.
__attribute__((target("avx2"))) inline __m256i LeftPackLanes(unsigned mask) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLeftPack.lanes[mask].data()));
}
#endif

}  // namespace bleedsim::detail
