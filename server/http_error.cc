#include "server/http_error.h"

#include <httplib.h>

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "server/json_body.h"

namespace needlerl::server {

namespace {

constexpr size_t kMaxMessageBytes = 400;

}  // namespace

void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field) {
  nlohmann::json body = {
      {"error", {{"code", code}, {"message", BriefText(message, kMaxMessageBytes)}}}};
  if (!field.empty()) body["error"]["field"] = BriefText(field, 100);
  res.status = status;
  res.set_content(SafeDump(body), "application/json");
}

}  // namespace needlerl::server
