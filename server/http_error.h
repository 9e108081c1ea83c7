// The error answer every route of the daemon shares (the public API, http_api.h, and the worker
// protocol, http_work.h): a handler throws ApiError, and the wrapper every handler runs in
// (http_route.h) turns it into the status and the body
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
//
// Thread safety: both are pure values and functions.
#ifndef NEEDLERL_SERVER_HTTP_ERROR_H_
#define NEEDLERL_SERVER_HTTP_ERROR_H_

#include <stdexcept>
#include <string>
#include <utility>

namespace httplib {
struct Response;
}  // namespace httplib

namespace needlerl::server {

// Thrown by handlers; the wrapper turns it into the error body with this status.
class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string code, const std::string& message, std::string field = "")
      : std::runtime_error(message),
        status(status),
        code(std::move(code)),
        field(std::move(field)) {}
  int status;
  std::string code;
  std::string field;
};

// Writes the error body with `status` into `res`.
void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field = "");

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_ERROR_H_
