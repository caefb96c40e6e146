// Prometheus text format: https://prometheus.io/docs/instrumenting/exposition_formats/
#include "metrics.h"

#include <sstream>

namespace bleedsim::server {

void Metrics::ObserveSteps(double seconds, std::uint64_t count) {
  std::lock_guard lock(mu_);
  for (std::size_t b = 0; b < kBuckets.size(); ++b) {
    if (seconds <= kBuckets[b]) step_buckets_[b] += count;
  }
  step_count_ += count;
  step_sum_ += seconds * static_cast<double>(count);
}

void Metrics::CountRequest(const std::string& route, const std::string& method, int status) {
  std::lock_guard lock(mu_);
  ++requests_[{route, method, status}];
}

std::string Metrics::Text() const {
  std::ostringstream out;
  auto counter = [&out](const char* name, const char* help, std::uint64_t value, const char* type = "counter") {
    out << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n'
        << name << ' ' << value << '\n';
  };
  counter("bleedsim_sessions", "Sessions hosted.", sessions.load(), "gauge");
  counter("bleedsim_connections", "Open TCP connections.", connections.load(), "gauge");
  counter("bleedsim_viewers", "Open WebSocket streams.", viewers.load(), "gauge");
  counter("bleedsim_steps_total", "Time steps taken by all sessions.", steps.load());
  counter("bleedsim_frames_total", "Frames simulated by all sessions.", frames.load());
  counter("bleedsim_frames_sent_total", "Frame messages written to viewers.", frames_sent.load());
  counter("bleedsim_frames_dropped_total", "Frames a slow viewer skipped (a newer one replaced them).",
          frames_dropped.load());
  counter("bleedsim_bytes_sent_total", "WebSocket message bytes written to viewers.", bytes_sent.load());
  counter("bleedsim_checkpoints_total", "Session checkpoints written.", checkpoints.load());
  counter("bleedsim_checkpoints_skipped_total", "Checkpoints found unreadable at start and skipped.",
          checkpoints_skipped.load());
  std::lock_guard lock(mu_);
  out << "# HELP bleedsim_step_seconds Wall-clock seconds per time step.\n"
      << "# TYPE bleedsim_step_seconds histogram\n";
  for (std::size_t b = 0; b < kBuckets.size(); ++b) {
    out << "bleedsim_step_seconds_bucket{le=\"" << kBuckets[b] << "\"} " << step_buckets_[b] << '\n';
  }
  out << "bleedsim_step_seconds_bucket{le=\"+Inf\"} " << step_count_ << '\n'
      << "bleedsim_step_seconds_sum " << step_sum_ << '\n'
      << "bleedsim_step_seconds_count " << step_count_ << '\n';
  out << "# HELP bleedsim_http_requests_total HTTP requests by route, method and status code.\n"
      << "# TYPE bleedsim_http_requests_total counter\n";
  for (const auto& [key, n] : requests_) {
    out << "bleedsim_http_requests_total{route=\"" << std::get<0>(key) << "\",method=\"" << std::get<1>(key)
        << "\",code=\"" << std::get<2>(key) << "\"} " << n << '\n';
  }
  return out.str();
}

}  // namespace bleedsim::server
