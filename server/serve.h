// `needlerl serve` with a given runner: the daemon's lifecycle (data directory lock, recovery of
// orphaned jobs, workers, HTTP, signal-driven graceful shutdown). commands.cc calls it with the
// in-process learner.
#ifndef NEEDLERL_SERVER_SERVE_H_
#define NEEDLERL_SERVER_SERVE_H_

#include <optional>
#include <string>

#include "server/commands.h"
#include "server/runner.h"

namespace needlerl::server {

// Runs until SIGTERM/SIGINT; returns the process exit code.
int ServeWith(const ServeOptions& options, JobRunner& runner);

struct ListenAddress {
  std::string host;
  int port = 0;
};
// "host:port" or "[v6]:port"; nothing if malformed.
std::optional<ListenAddress> ParseListen(const std::string& text);
bool IsLoopback(const std::string& host);

// The token from `token_file`, else from NEEDLERL_TOKEN, else empty; sets `error` on failure.
std::string LoadToken(const std::string& token_file, std::string* error);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SERVE_H_
