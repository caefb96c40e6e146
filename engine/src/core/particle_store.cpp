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
  // In place, cycle by cycle: no second copy of a column is ever held.
  std::vector<bool> done(order.size());
  ForEachColumn([&](std::string_view, auto& column) {
    done.assign(order.size(), false);
    for (std::size_t start = 0; start < order.size(); ++start) {
      if (done[start] || order[start] == start) continue;
      auto carried = column[start];
      std::size_t k = start;
      while (true) {
        done[k] = true;
        const std::size_t from = order[k];
        if (from == start) {
          column[k] = carried;
          break;
        }
        column[k] = column[from];
        k = from;
      }
    }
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
