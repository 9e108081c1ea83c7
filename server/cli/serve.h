// `needlerl serve` with a given runner: the daemon's lifecycle (data directory lock, recovery of
// orphaned jobs, workers, HTTP, signal-driven graceful shutdown). commands.cc calls it with the
// in-process learner.
#ifndef NEEDLERL_SERVER_SERVE_H_
#define NEEDLERL_SERVER_SERVE_H_

#include <optional>
#include <string>

#include "base/status.h"
#include "server/cli/commands.h"
#include "server/jobs/runner.h"

namespace needlerl::server {

// Runs until SIGTERM/SIGINT; returns the process exit code (base/exit_codes.h): 0 after a clean
// stop, kExitConfig on a configuration error, 69 (unavailable) when the data directory is in use
// or the port cannot be bound. An empty data_dir or web_dir is the install's default
// (install_paths.h); a missing dashboard is logged as a warning.
// Under systemd (Type=notify) it sends READY=1 once the store is open and the port bound, and
// STOPPING=1 when a signal starts the shutdown.
int ServeWith(const ServeOptions& options, JobRunner& runner);

// `needlerl work` with a given runner (work.cc): runs one job for the daemon at
// options.server_url and returns the process exit code (0 when the outcome was recorded and was
// not a failure, 1 on failure, 2 on a usage error, 3 when the daemon no longer holds the job for
// this step). SIGTERM and SIGINT stop the run with a checkpoint; the job goes back to the queue.
int WorkWith(const WorkOptions& options, JobRunner& runner);

struct ListenAddress {
  std::string host;
  int port = 0;
};
// "host:port" or "[v6]:port"; nothing if malformed.
std::optional<ListenAddress> ParseListen(const std::string& text);
bool IsLoopback(const std::string& host);

// The token from `token_file`, else from the systemd credential $CREDENTIALS_DIRECTORY/token when
// that file exists, else from NEEDLERL_TOKEN, else empty. A token read from a file must be at
// least 16 characters (else an invalid_argument error; io_error when the file cannot be read).
Result<std::string> LoadToken(const std::string& token_file);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SERVE_H_
