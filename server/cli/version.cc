#include <openssl/crypto.h>
#include <spdlog/version.h>
#include <sqlite3.h>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/cli/commands.h"

namespace needlerl::server {

std::string SqliteVersion() { return sqlite3_libversion(); }
std::string HttplibVersion() { return CPPHTTPLIB_VERSION; }
std::string JsonVersion() {
  return std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_PATCH);
}
std::string SpdlogVersion() {
  return std::to_string(SPDLOG_VER_MAJOR) + "." + std::to_string(SPDLOG_VER_MINOR) + "." +
         std::to_string(SPDLOG_VER_PATCH);
}
std::string OpensslVersion() { return OpenSSL_version(OPENSSL_VERSION); }

}  // namespace needlerl::server
