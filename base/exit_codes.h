// The one table of the exit codes every needlerl subcommand uses, what each means, and which
// error code (base/status.h) leads to which. `needlerl --help` and the man page print the table
// (ExitCodeTable), so a script can rely on one meaning per number whatever the subcommand:
// `needlerl job wait` and `needlerl run` exit 1 for a failed job, every subcommand exits 2 for a
// usage error, 69 when the daemon cannot be reached, 78 for a configuration error.
//
// The numbers above 63 are sysexits.h's (EX_DATAERR ... EX_CONFIG), which systemd and shells
// know; the small ones are a job's outcomes and the command line's own.
//
// Thread safety: constant tables and pure functions.
#ifndef NEEDLERL_BASE_EXIT_CODES_H_
#define NEEDLERL_BASE_EXIT_CODES_H_

#include <array>
#include <string>
#include <string_view>

#include "base/status.h"

namespace needlerl {

namespace exit_code {
inline constexpr int kOk = 0;             // success; a waited-for job succeeded
inline constexpr int kJobFailed = 1;      // the job ended failed
inline constexpr int kUsage = 2;          // unknown subcommand, missing or bad option or value
inline constexpr int kClaimLost = 3;      // work: the daemon no longer holds the job for this step
inline constexpr int kJobCancelled = 4;   // the job ended cancelled
inline constexpr int kConflict = 5;       // the job's state does not allow the action (409)
inline constexpr int kDataError = 65;     // EX_DATAERR: a spec or request the daemon refuses
inline constexpr int kNotFound = 66;      // EX_NOINPUT: no such job, checkpoint or input file
inline constexpr int kUnavailable = 69;   // EX_UNAVAILABLE: daemon unreachable or failing;
                                          // serve: port or data directory in use
inline constexpr int kIoError = 74;       // EX_IOERR: a file not written, a digest mismatch
                                          // (here or in the daemon's checkpoint)
inline constexpr int kTryAgain = 75;      // EX_TEMPFAIL: stopped and checkpointed, queue full,
                                          // daemon's storage full, wait timed out
inline constexpr int kNoPermission = 77;  // EX_NOPERM: the daemon refused the token
inline constexpr int kConfig = 78;        // EX_CONFIG: a config file, token file, data
                                          // directory or database that cannot be used
}  // namespace exit_code

struct ExitCodeRow {
  int code;
  std::string_view meaning;
};

// Every exit code, in increasing order, with what it means for a person reading --help.
inline constexpr std::array<ExitCodeRow, 13> kExitCodes = {{
    {exit_code::kOk, "success; for job wait and job submit --wait: the job succeeded"},
    {exit_code::kJobFailed, "the job failed (job wait, job submit --wait, run, work)"},
    {exit_code::kUsage, "usage error: an unknown subcommand, a missing or bad option or value"},
    {exit_code::kClaimLost, "work: the daemon no longer holds the job for this batch step"},
    {exit_code::kJobCancelled, "the job was cancelled (job wait, job submit --wait, run, work)"},
    {exit_code::kConflict,
     "the job's state does not allow it (cancel a finished job, delete a running one)"},
    {exit_code::kDataError, "a spec or request that is refused (invalid spec, bad parameter)"},
    {exit_code::kNotFound, "no such job or checkpoint, or an input file that cannot be read"},
    {exit_code::kUnavailable,
     "the daemon cannot be reached or failed (5xx); serve: the port or data directory is in use"},
    {exit_code::kIoError,
     "a file cannot be written, or a checkpoint does not match its sha256 (a download, or the "
     "daemon's file: checkpoint_corrupt)"},
    {exit_code::kTryAgain,
     "try again later: stopped by a signal after a checkpoint (run, work), the queue is full, "
     "the daemon's data directory cannot take writes (507), or job wait --timeout passed"},
    {exit_code::kNoPermission, "the daemon refused the token (401, 403)"},
    {exit_code::kConfig,
     "configuration error: a config file, token file, data directory or database that cannot "
     "be used"},
}};

// The exit code of a command that ends with `status` (kOk for OK): what each error code means
// for a script.
constexpr int ExitCodeFor(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk:
      return exit_code::kOk;
    case ErrorCode::kNotFound:
      return exit_code::kNotFound;
    case ErrorCode::kConflict:
    case ErrorCode::kIdempotencyConflict:
    case ErrorCode::kNotAnAblation:
    case ErrorCode::kLeaseLost:
    case ErrorCode::kNotClaimed:
    case ErrorCode::kStaleAttempt:
    case ErrorCode::kInputsMissing:
    case ErrorCode::kOffsetGap:
      return exit_code::kConflict;
    case ErrorCode::kUnauthorized:
    case ErrorCode::kForbiddenOrigin:
      return exit_code::kNoPermission;
    case ErrorCode::kQueueFull:
    case ErrorCode::kTooManyStreams:
    case ErrorCode::kStorageFull:
    case ErrorCode::kStorageUnwritable:
      return exit_code::kTryAgain;
    case ErrorCode::kIoError:
    case ErrorCode::kChecksumMismatch:
    case ErrorCode::kCheckpointCorrupt:
      return exit_code::kIoError;
    case ErrorCode::kInternal:
    case ErrorCode::kStorageError:
    case ErrorCode::kUnavailable:
    case ErrorCode::kMisdirectedRequest:
      return exit_code::kUnavailable;
    case ErrorCode::kDiverged:
    case ErrorCode::kOutOfMemory:
    case ErrorCode::kWorkerLost:
    case ErrorCode::kDependency:
      return exit_code::kJobFailed;
    case ErrorCode::kCancelled:
      return exit_code::kJobCancelled;
    default:
      return exit_code::kDataError;  // the request itself: a spec, body, header or parameter
  }
}

// The table as --help's footer and the man page print it: "Exit status:" then one line per code.
inline std::string ExitCodeTable() {
  std::string out = "Exit status (every subcommand):\n";
  for (const ExitCodeRow& row : kExitCodes) {
    std::string code = std::to_string(row.code);
    out += "  " + code + std::string(4 - code.size(), ' ') + std::string(row.meaning) + "\n";
  }
  return out;
}

}  // namespace needlerl

#endif  // NEEDLERL_BASE_EXIT_CODES_H_
