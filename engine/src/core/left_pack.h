// For each 8-bit mask, the permutation of eight 32-bit lanes that packs the set lanes to the left
// (in order): the vector loops' way of keeping some of eight lanes with one permute.
#pragma once

#include <array>
#include <cstdint>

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

}  // namespace bleedsim::detail
