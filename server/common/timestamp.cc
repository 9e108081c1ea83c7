#include "server/common/timestamp.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>

namespace needlerl::server {

std::string Rfc3339Millis(int64_t ms) {
  const int64_t whole = ms >= 0 ? ms / 1000 : (ms - 999) / 1000;  // floor, before 1970 too
  const std::time_t seconds = static_cast<std::time_t>(whole);
  std::tm utc{};
  ::gmtime_r(&seconds, &utc);
  char out[40];
  std::snprintf(out, sizeof out, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", utc.tm_year + 1900,
                utc.tm_mon + 1, utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec,
                static_cast<int>(ms - whole * 1000));
  return out;
}

std::string Rfc3339(double unix_seconds) {
  return Rfc3339Millis(static_cast<int64_t>(std::floor(unix_seconds * 1000)));
}

nlohmann::json Rfc3339OrNull(const std::optional<double>& unix_seconds) {
  return unix_seconds ? nlohmann::json(Rfc3339(*unix_seconds)) : nlohmann::json();
}

}  // namespace needlerl::server
