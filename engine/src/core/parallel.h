// The one loop abstraction: every parallel loop is named, so it can be timed or moved.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <cstddef>

namespace bleedsim::detail {

/// @brief Runs fn(i) for i in [0, n) on the current TBB arena. `name` documents the loop.
template <class Fn>
void ParallelFor(const char* /*name*/, std::size_t n, Fn&& fn) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i != r.end(); ++i) fn(i);
                    });
}

/// @brief Runs fn(begin, end) on chunks of [0, n) (for loops that keep chunk-local state).
template <class Fn>
void ParallelForChunks(const char* /*name*/, std::size_t n, std::size_t grain, Fn&& fn) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain),
                    [&](const tbb::blocked_range<std::size_t>& r) { fn(r.begin(), r.end()); });
}

/// @brief Reduces fn(i) over [0, n) with `combine`, starting from `identity`. The range is cut
/// into the same chunks and their results combined in the same order whatever the threads, so a
/// sum rounds the same on one thread as on many: a run's course does not depend on the scheduler.
template <class T, class Fn, class Combine>
T ParallelReduce(const char* /*name*/, std::size_t n, T identity, Fn&& fn, Combine&& combine) {
  return tbb::parallel_deterministic_reduce(
      tbb::blocked_range<std::size_t>(0, n, 512), identity,
      [&](const tbb::blocked_range<std::size_t>& r, T acc) {
        for (std::size_t i = r.begin(); i != r.end(); ++i) acc = combine(acc, fn(i));
        return acc;
      },
      combine);
}

}  // namespace bleedsim::detail
