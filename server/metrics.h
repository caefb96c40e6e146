// Server metrics, exposed at /metrics in the Prometheus text format (version 0.0.4).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <tuple>

namespace bleedsim::server {

class Metrics {
 public:
  std::atomic<std::uint64_t> steps{0};
  std::atomic<std::uint64_t> frames{0};           ///< frames simulated
  std::atomic<std::uint64_t> frames_sent{0};      ///< frame messages written to viewers
  std::atomic<std::uint64_t> frames_dropped{0};   ///< replaced by a newer frame before sending
  std::atomic<std::uint64_t> bytes_sent{0};       ///< WebSocket bytes to viewers
  std::atomic<std::uint64_t> connections{0};      ///< open TCP connections
  std::atomic<std::uint64_t> viewers{0};          ///< open WebSocket streams
  std::atomic<std::uint64_t> checkpoints{0};
  std::atomic<std::uint64_t> checkpoints_skipped{0};  ///< unreadable checkpoints at start
  std::atomic<std::uint64_t> sessions{0};

  /// @brief Counts `count` steps that took `seconds` each.
  void ObserveSteps(double seconds, std::uint64_t count);
  /// @brief Counts a request by route template ("/api/v1/sessions/{id}"), method and status.
  void CountRequest(const std::string& route, const std::string& method, int status);
  /// @brief The Prometheus text exposition of everything above.
  std::string Text() const;

 private:
  static constexpr std::array<double, 10> kBuckets = {1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0};
  mutable std::mutex mu_;
  std::array<std::uint64_t, kBuckets.size()> step_buckets_{};
  std::uint64_t step_count_ = 0;
  double step_sum_ = 0.0;
  std::map<std::tuple<std::string, std::string, int>, std::uint64_t> requests_;
};

}  // namespace bleedsim::server
