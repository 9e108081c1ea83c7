#include "server/http/http_error.h"

#include <httplib.h>

#include <cstddef>
#include <string>

#include <nlohmann/json.hpp>

#include "server/common/json_text.h"

namespace needlerl::server {

namespace {

constexpr size_t kMaxMessageBytes = 400;

}  // namespace

void SetError(httplib::Response& res, const Status& error) {
  SetError(res, HttpStatus(error.code()), error);
}

void SetError(httplib::Response& res, int status, const Status& error) {
  nlohmann::json body = {{"error",
                          {{"code", std::string(error.code_name())},
                           {"message", BriefText(error.message(), kMaxMessageBytes)}}}};
  if (!error.field().empty()) body["error"]["field"] = BriefText(error.field(), 100);
  res.status = status;
  res.set_content(SafeDump(body), "application/json");
}

}  // namespace needlerl::server
