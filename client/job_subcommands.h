// The subcommands of `needlerl job` (job_command.h), one function each, over a shared context;
// internal to the client module: job_command.cc dispatches to them.
//
// Thread safety: as job_command.h's.
#ifndef NEEDLERL_CLIENT_JOB_SUBCOMMANDS_H_
#define NEEDLERL_CLIENT_JOB_SUBCOMMANDS_H_

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "client/api_client.h"
#include "client/job_command.h"

namespace needlerl::client {

struct JobContext {
  const JobOptions& options;
  ApiClient& api;
  std::string command;  // "needlerl job submit", for messages
};

// Prints "<command>: <what failed>" to stderr; the exit code of `status` (base/exit_codes.h).
int Fail(const JobContext& c, const Status& status);
// "/api/v1/jobs/<id>" and more.
std::string JobPath(int64_t id, const std::string& rest = "");
// The exit code of a job that ended in `state`: 0 succeeded, 1 failed, 4 cancelled.
int ExitCodeOfState(const std::string& state);
// "job 12 failed: diverged: critic loss is NaN at step 5000", or "job 12 succeeded".
std::string EndLine(const nlohmann::json& job);

int SubmitJob(const JobContext& c);
int ListJobs(const JobContext& c);
int ShowStatus(const JobContext& c);
// cancel, retry or delete (`action`) of every id; the first failure's exit code.
int ActOnJobs(const JobContext& c, const std::string& action);
int ShowLogs(const JobContext& c);
// Follows job `id` until it ends (or options.timeout_s passes); prints its end line (the job
// with --json) and returns ExitCodeOfState, 75 on a timeout.
int WaitForJob(const JobContext& c, int64_t id);
int DownloadCheckpoint(const JobContext& c);
int ShowReport(const JobContext& c);
// Prints a dry run's answer (POST /jobs?dry_run=true) for a person.
void PrintDryRun(const nlohmann::json& answer);

}  // namespace needlerl::client

#endif  // NEEDLERL_CLIENT_JOB_SUBCOMMANDS_H_
