// Whole-store operations on the particle columns: resize, reorder, erase.
#include <bleedsim/particles.h>

#include <type_traits>

namespace bleedsim {

void ParticleStore::Resize(std::size_t n) {
  ForEachColumn([n](std::string_view, auto& column) {
    const std::size_t old = column.size();
    column.resize(n);
    // Numbers are value-initialised to zero; Eigen's vectors are not, so zero them.
    using T = typename std::decay_t<decltype(column)>::value_type;
    if constexpr (!std::is_arithmetic_v<T> && !std::is_enum_v<T>) {
      for (std::size_t k = old; k < n; ++k) column[k].setZero();
    }
  });
}

void ParticleStore::Permute(const std::vector<std::uint32_t>& order) {
  // Column by column, gathered into a copy that then takes the column's place: the cycles of an
  // in-place permutation cost a random write and a flag a particle besides the random read, and
  // the copy is one column's at a time.
  ForEachColumn([&](std::string_view, auto& column) {
    std::decay_t<decltype(column)> permuted(order.size());
    for (std::size_t k = 0; k < order.size(); ++k) permuted[k] = column[order[k]];
    column.swap(permuted);
  });
}

std::size_t ParticleStore::EraseIf(const std::vector<std::uint8_t>& flag) {
  const std::size_t n = Size();
  std::size_t kept = 0;
  ForEachColumn([&](std::string_view, auto& column) {
    std::size_t w = 0;
    for (std::size_t r = 0; r < n; ++r) {
      if (!flag[r]) column[w++] = column[r];
    }
    column.resize(w);
    kept = w;
  });
  return n - kept;
}

std::size_t ParticleStore::Bytes() const {
  std::size_t bytes = 0;
  ForEachColumn([&bytes](std::string_view, auto& column) {
    bytes += column.capacity() * sizeof(column[0]);
  });
  return bytes;
}

}  // namespace bleedsim
