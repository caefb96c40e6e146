// The server's log lines.
#include "log.h"

#include <chrono>
#include <ctime>
#include <iostream>

namespace bleedsim::server {

std::string NowIso() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char buf[32];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void LogEvent(nlohmann::json event) {
  event["ts"] = NowIso();
  // Paths and messages from clients may hold invalid UTF-8: replaced, never thrown on.
  std::cerr << event.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace bleedsim::server
