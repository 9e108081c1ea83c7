#include <sqlite3.h>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/commands.h"

namespace needlerl::server {

std::string SqliteVersion() { return sqlite3_libversion(); }
std::string HttplibVersion() { return CPPHTTPLIB_VERSION; }
std::string JsonVersion() {
  return std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_PATCH);
}

}  // namespace needlerl::server
