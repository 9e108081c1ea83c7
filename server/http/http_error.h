// The error answer every route of the daemon shares (the public API, http_api.h, and the worker
// protocol, http_work.h): the one place a Status (base/status.h) becomes HTTP. A handler throws
// ApiError, and the wrapper every handler runs in (http_route.h) turns it into the status of its
// code (kHttpStatuses below) and the body
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
// Throwing is the HTTP layer's alone (a handler's way out to the wrapper); functions outside it
// return Status or Result, and a handler throws ApiError(status) with what they returned.
//
// Thread safety: pure values, constant tables and functions.
#ifndef NEEDLERL_SERVER_HTTP_ERROR_H_
#define NEEDLERL_SERVER_HTTP_ERROR_H_

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>

#include "base/status.h"

namespace httplib {
struct Response;
}  // namespace httplib

namespace needlerl::server {

struct HttpStatusOf {
  ErrorCode code;
  int status;
};

// The one table of the HTTP status each error code answers with, in ErrorCode's order.
inline constexpr std::array<HttpStatusOf, kErrorCodes.size()> kHttpStatuses = {{
    {ErrorCode::kOk, 200},
    {ErrorCode::kInvalidSpec, 400},
    {ErrorCode::kInvalidArgument, 400},
    {ErrorCode::kIoError, 500},
    {ErrorCode::kNotFound, 404},
    {ErrorCode::kConflict, 409},
    {ErrorCode::kDiverged, 500},  // a job's reason, not an answer
    {ErrorCode::kInternal, 500},
    {ErrorCode::kOutOfMemory, 500},  // a job's reason, not an answer
    {ErrorCode::kCancelled, 500},    // a job's reason, not an answer
    {ErrorCode::kDependency, 500},   // a job's reason, not an answer
    {ErrorCode::kWorkerLost, 500},   // a job's reason, not an answer
    {ErrorCode::kInvalidBody, 400},
    {ErrorCode::kMalformedJson, 400},
    {ErrorCode::kInvalidHeader, 400},
    {ErrorCode::kInvalidParameter, 400},
    {ErrorCode::kBadPath, 400},
    {ErrorCode::kChecksumMismatch, 400},
    {ErrorCode::kHttpError, 400},  // httplib's own status, where it sets one (SetError's)
    {ErrorCode::kUnauthorized, 401},
    {ErrorCode::kForbiddenOrigin, 403},
    {ErrorCode::kMethodNotAllowed, 405},
    {ErrorCode::kLengthRequired, 411},
    {ErrorCode::kBodyTooLarge, 413},
    {ErrorCode::kUnsupportedMediaType, 415},
    {ErrorCode::kRangeNotSatisfiable, 416},
    {ErrorCode::kMisdirectedRequest, 421},
    {ErrorCode::kQueueFull, 429},
    {ErrorCode::kTooManyStreams, 503},
    {ErrorCode::kStorageError, 503},
    {ErrorCode::kStorageFull, 507},
    {ErrorCode::kStorageUnwritable, 507},
    {ErrorCode::kCheckpointCorrupt, 500},
    {ErrorCode::kIdempotencyConflict, 409},
    {ErrorCode::kLeaseLost, 409},
    {ErrorCode::kNotClaimed, 409},
    {ErrorCode::kStaleAttempt, 409},
    {ErrorCode::kInputsMissing, 409},
    {ErrorCode::kNotAnAblation, 409},
    {ErrorCode::kOffsetGap, 409},
    {ErrorCode::kUnavailable, 503},  // the client's, not an answer
}};

namespace http_error_internal {
constexpr bool TableInEnumOrder() {
  for (size_t i = 0; i < kHttpStatuses.size(); ++i) {
    if (static_cast<size_t>(kHttpStatuses[i].code) != i) return false;
  }
  return true;
}
}  // namespace http_error_internal
static_assert(http_error_internal::TableInEnumOrder(),
              "kHttpStatuses must list every ErrorCode, in order");

// The HTTP status an error of `code` answers with.
constexpr int HttpStatus(ErrorCode code) { return kHttpStatuses[static_cast<size_t>(code)].status; }

// Thrown by handlers; the wrapper turns it into the error body with its code's status.
class ApiError : public std::runtime_error {
 public:
  explicit ApiError(Status error) : std::runtime_error(error.message()), error_(std::move(error)) {}
  ApiError(ErrorCode code, std::string message, std::string field = "")
      : ApiError(Status(code, std::move(message), std::move(field))) {}

  const Status& error() const { return error_; }
  int status() const { return HttpStatus(error_.code()); }

 private:
  Status error_;
};

// Writes the error body of `error` into `res`, with its code's status (or `status`, for the
// answers httplib gives itself).
void SetError(httplib::Response& res, const Status& error);
void SetError(httplib::Response& res, int status, const Status& error);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_ERROR_H_
