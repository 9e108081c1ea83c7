// The one error type of every library: a Status is OK or an error code from the one table below,
// a message for a person, and the field at fault (a dotted path into a spec or body, or empty).
// Result<T> is a T or an error Status. Functions return them for expected failures (a spec the
// learner refuses, a file that cannot be read); exceptions are for bugs. The HTTP layer maps a
// code to its status in one place (server/http/http_error.h) and writes the three parts as
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
//
// Thread safety: values; constant tables and pure functions.
#ifndef NEEDLERL_BASE_STATUS_H_
#define NEEDLERL_BASE_STATUS_H_

#include <array>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace needlerl {

// Every error code the project reports, on the wire (the HTTP error body, a failed job's
// error_reason) by its name in kErrorCodes. Listed in the order of the table.
enum class ErrorCode : uint8_t {
  kOk,
  // Expected failures any library returns; also a failed job's reason.
  kInvalidSpec,      // a job spec (or its learning part) is refused; `field` names where
  kInvalidArgument,  // another input is unusable: an option, a file's content
  kIoError,          // a file cannot be read or written
  kNotFound,         // what was asked for does not exist
  kConflict,         // the request does not fit the current state
  kDiverged,         // training produced non-finite values
  kInternal,         // a bug, or a failure without a better class
  // A job's reasons beyond those, set by the queue (server/store/job_queue_lifecycle.cc,
  // server/exec/slurm_lookup.cc).
  kOutOfMemory,
  kCancelled,
  kDependency,
  kWorkerLost,
  // The HTTP layer's own (server/http/, server/api/): what is wrong with the request itself.
  kInvalidBody,
  kMalformedJson,
  kInvalidHeader,
  kInvalidParameter,
  kBadPath,
  kChecksumMismatch,
  kHttpError,  // an error httplib answers itself (a bad request line, an unparsable Range)
  kUnauthorized,
  kForbiddenOrigin,
  kMethodNotAllowed,
  kLengthRequired,
  kBodyTooLarge,
  kUnsupportedMediaType,
  kRangeNotSatisfiable,
  kMisdirectedRequest,
  kQueueFull,
  kTooManyStreams,
  kStorageError,
  // The data directory cannot take writes (server/store/storage_health.h): a state the daemon waits
  // out, never a job's failure; submissions meanwhile are answered 507.
  kStorageFull,        // no space left (ENOSPC, a quota, SQLite's "database or disk is full")
  kStorageUnwritable,  // read-only or failing (EROFS, EACCES, EIO, SQLite's read-only errors)
  kCheckpointCorrupt,  // a checkpoint file's bytes do not match its recorded sha256
  // The queue's conflicts a request meets (409 besides conflict).
  kIdempotencyConflict,
  kLeaseLost,
  kNotClaimed,
  kStaleAttempt,
  kInputsMissing,  // a batch step's prior or checkpoint is gone (its job has failed)
  kNotAnAblation,
  kOffsetGap,
  // The command-line client's own (client/): the daemon could not be reached, or did not answer.
  kUnavailable,
};

struct ErrorCodeName {
  ErrorCode code;
  std::string_view name;  // snake_case, as on the wire
};

// The one table of error codes and their names.
inline constexpr std::array<ErrorCodeName, 41> kErrorCodes = {{
    {ErrorCode::kOk, "ok"},
    {ErrorCode::kInvalidSpec, "invalid_spec"},
    {ErrorCode::kInvalidArgument, "invalid_argument"},
    {ErrorCode::kIoError, "io_error"},
    {ErrorCode::kNotFound, "not_found"},
    {ErrorCode::kConflict, "conflict"},
    {ErrorCode::kDiverged, "diverged"},
    {ErrorCode::kInternal, "internal"},
    {ErrorCode::kOutOfMemory, "out_of_memory"},
    {ErrorCode::kCancelled, "cancelled"},
    {ErrorCode::kDependency, "dependency"},
    {ErrorCode::kWorkerLost, "worker_lost"},
    {ErrorCode::kInvalidBody, "invalid_body"},
    {ErrorCode::kMalformedJson, "malformed_json"},
    {ErrorCode::kInvalidHeader, "invalid_header"},
    {ErrorCode::kInvalidParameter, "invalid_parameter"},
    {ErrorCode::kBadPath, "bad_path"},
    {ErrorCode::kChecksumMismatch, "checksum_mismatch"},
    {ErrorCode::kHttpError, "http_error"},
    {ErrorCode::kUnauthorized, "unauthorized"},
    {ErrorCode::kForbiddenOrigin, "forbidden_origin"},
    {ErrorCode::kMethodNotAllowed, "method_not_allowed"},
    {ErrorCode::kLengthRequired, "length_required"},
    {ErrorCode::kBodyTooLarge, "body_too_large"},
    {ErrorCode::kUnsupportedMediaType, "unsupported_media_type"},
    {ErrorCode::kRangeNotSatisfiable, "range_not_satisfiable"},
    {ErrorCode::kMisdirectedRequest, "misdirected_request"},
    {ErrorCode::kQueueFull, "queue_full"},
    {ErrorCode::kTooManyStreams, "too_many_streams"},
    {ErrorCode::kStorageError, "storage_error"},
    {ErrorCode::kStorageFull, "storage_full"},
    {ErrorCode::kStorageUnwritable, "storage_unwritable"},
    {ErrorCode::kCheckpointCorrupt, "checkpoint_corrupt"},
    {ErrorCode::kIdempotencyConflict, "idempotency_conflict"},
    {ErrorCode::kLeaseLost, "lease_lost"},
    {ErrorCode::kNotClaimed, "not_claimed"},
    {ErrorCode::kStaleAttempt, "stale_attempt"},
    {ErrorCode::kInputsMissing, "inputs_missing"},
    {ErrorCode::kNotAnAblation, "not_an_ablation"},
    {ErrorCode::kOffsetGap, "offset_gap"},
    {ErrorCode::kUnavailable, "unavailable"},
}};

namespace status_internal {
constexpr bool TableInEnumOrder() {
  for (size_t i = 0; i < kErrorCodes.size(); ++i) {
    if (static_cast<size_t>(kErrorCodes[i].code) != i) return false;
  }
  return true;
}
}  // namespace status_internal
static_assert(status_internal::TableInEnumOrder(), "kErrorCodes must list ErrorCode in order");
static_assert(static_cast<size_t>(ErrorCode::kUnavailable) + 1 == kErrorCodes.size(),
              "every ErrorCode has a row in kErrorCodes");

// The wire name of `code`.
constexpr std::string_view CodeName(ErrorCode code) {
  return kErrorCodes[static_cast<size_t>(code)].name;
}

// The code named `name`, or nothing.
constexpr std::optional<ErrorCode> CodeFromName(std::string_view name) {
  for (const ErrorCodeName& entry : kErrorCodes) {
    if (entry.name == name) return entry.code;
  }
  return std::nullopt;
}

class [[nodiscard]] Status {
 public:
  Status() = default;  // OK
  Status(ErrorCode code, std::string message, std::string field = "")
      : code_(code), message_(std::move(message)), field_(std::move(field)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  std::string_view code_name() const { return CodeName(code_); }
  const std::string& message() const { return message_; }
  const std::string& field() const { return field_; }

  // "field: message", or the message alone when no field is named; "ok" for OK.
  std::string ToString() const {
    if (ok()) return "ok";
    return field_.empty() ? message_ : field_ + ": " + message_;
  }
  // The same error with `prefix` before its field (a spec nested in another); OK stays OK.
  Status WithFieldPrefix(std::string_view prefix) const {
    if (ok()) return *this;
    return Status(code_, message_, std::string(prefix) + field_);
  }
  // The same error with `prefix` before its message ("checkpoint at step 5: " + ...).
  Status WithMessagePrefix(std::string_view prefix) const {
    if (ok()) return *this;
    return Status(code_, std::string(prefix) + message_, field_);
  }

  friend bool operator==(const Status&, const Status&) = default;

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
  std::string field_;
};

// The errors libraries return most (a spec error always names its field); other codes, or a
// field with them, through the constructor.
inline Status InvalidSpecError(std::string field, std::string message) {
  return Status(ErrorCode::kInvalidSpec, std::move(message), std::move(field));
}
inline Status InvalidArgumentError(std::string message) {
  return Status(ErrorCode::kInvalidArgument, std::move(message));
}
inline Status IoError(std::string message) {
  return Status(ErrorCode::kIoError, std::move(message));
}
inline Status NotFoundError(std::string message) {
  return Status(ErrorCode::kNotFound, std::move(message));
}
inline Status ConflictError(std::string message) {
  return Status(ErrorCode::kConflict, std::move(message));
}
inline Status DivergedError(std::string message) {
  return Status(ErrorCode::kDiverged, std::move(message));
}
inline Status InternalError(std::string message) {
  return Status(ErrorCode::kInternal, std::move(message));
}

// Whether `error` says the storage cannot take writes now (kStorageFull, kStorageUnwritable):
// what a caller waits out rather than fails on.
inline bool IsStorageFault(const Status& error) {
  return error.code() == ErrorCode::kStorageFull || error.code() == ErrorCode::kStorageUnwritable;
}

// The error of a write that failed with `errno_value`: kStorageFull for no space (ENOSPC,
// EDQUOT), kStorageUnwritable for a read-only or failing file system (EROFS, EACCES, EPERM,
// EIO), io_error otherwise. `message` says what was written; the cause is appended.
inline Status WriteError(int errno_value, std::string message) {
  message += std::string(": ") + std::strerror(errno_value);
  switch (errno_value) {
    case ENOSPC:
    case EDQUOT:
      return Status(ErrorCode::kStorageFull, std::move(message));
    case EROFS:
    case EACCES:
    case EPERM:
    case EIO:
      return Status(ErrorCode::kStorageUnwritable, std::move(message));
    default:
      return Status(ErrorCode::kIoError, std::move(message));
  }
}

// A T, or the error why there is none. value() (and * and ->) of an error is a bug: it throws
// std::logic_error. An OK Status given as the error becomes an internal error (also a bug).
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::in_place_index<0>, std::move(value)) {}  // NOLINT: implicit
  Result(Status status)                                                  // NOLINT: implicit
      : value_(std::in_place_index<1>,
               status.ok() ? InternalError("Result made from an OK status") : std::move(status)) {}

  bool ok() const { return value_.index() == 0; }
  // OK when there is a value, else the error.
  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<1>(value_);
  }

  T& value() & {
    Check();
    return std::get<0>(value_);
  }
  const T& value() const& {
    Check();
    return std::get<0>(value_);
  }
  T&& value() && {
    Check();
    return std::get<0>(std::move(value_));
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  // The value, or `fallback` when there is none.
  template <typename U>
  T value_or(U&& fallback) const& {
    return ok() ? std::get<0>(value_) : static_cast<T>(std::forward<U>(fallback));
  }

 private:
  void Check() const {
    if (!ok())
      throw std::logic_error("Result::value() of an error: " + std::get<1>(value_).ToString());
  }
  std::variant<T, Status> value_;
};

}  // namespace needlerl

#endif  // NEEDLERL_BASE_STATUS_H_
