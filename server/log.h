// The server's log: one JSON line per event on stderr, stamped in UTC.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

namespace bleedsim::server {

/// @brief The time now as ISO 8601 in UTC, to the second ("2026-12-12T06:00:00Z").
std::string NowIso();

/// @brief Writes the event with a "ts" stamp as one line on stderr.
void LogEvent(nlohmann::json event);

}  // namespace bleedsim::server
