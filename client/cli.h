// The command line of `needlerl job ...` (CLI11): its subcommands and options, parsed into a
// JobOptions (job_command.h). server/cli/main.cc adds it beside the daemon's subcommands.
//
// Thread safety: the parser keeps references into the JobCli; build and parse on one thread.
#ifndef NEEDLERL_CLIENT_CLI_H_
#define NEEDLERL_CLIENT_CLI_H_

#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "client/job_command.h"

namespace needlerl::client {

struct JobCli {
  JobOptions options;
  CLI::App* command = nullptr;                             // `job`
  std::vector<std::pair<std::string, CLI::App*>> actions;  // submit, list, ...
};

// Adds `job` and its subcommands to `app`, parsing into `cli` (which must stay where it is).
void AddJobCommand(CLI::App& app, JobCli& cli);

// Runs the `job` subcommand that was parsed; its exit code.
int RunParsedJob(const JobCli& cli);

}  // namespace needlerl::client

#endif  // NEEDLERL_CLIENT_CLI_H_
