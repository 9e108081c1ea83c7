// Times as the API and the daemon's log write them: RFC 3339 in UTC with milliseconds,
// "2025-01-02T03:04:05.678Z" (the OpenAPI document's Timestamp). The database keeps Unix seconds.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_TIMESTAMP_H_
#define NEEDLERL_SERVER_TIMESTAMP_H_

#include <cstdint>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

namespace needlerl::server {

// `unix_ms`, milliseconds since 1970-01-01T00:00:00Z, as RFC 3339.
std::string Rfc3339Millis(int64_t unix_ms);
// `unix_seconds` (rounded down to the millisecond) as RFC 3339.
std::string Rfc3339(double unix_seconds);

// The same as a JSON string, or null when there is no time.
nlohmann::json Rfc3339OrNull(const std::optional<double>& unix_seconds);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_TIMESTAMP_H_
