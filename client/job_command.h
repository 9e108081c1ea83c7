// `needlerl job SUBCOMMAND`: the daemon's jobs from a shell, over its REST API alone
// (api_client.h), as `ray job`, `sbatch --wait` / `squeue` / `scancel` and `mlflow artifacts
// download` are for theirs:
//   submit FILE|-      POST /jobs (an Idempotency-Key, so a retried submission makes one job);
//                      --wait waits as `wait` does; --dry-run asks for the expansion and the cost
//                      estimate and stores nothing
//   list               GET /jobs with the API's filters, newest first, as a table (--json: the
//                      API's objects, one page or --all)
//   status ID          GET /jobs/{id}
//   logs ID [-f]       the job's event log from its event stream; -f follows it until the job
//                      ends, reconnecting with Last-Event-ID
//   wait ID            follows the job until it ends; the exit code is its outcome
//   cancel|retry|delete ID...
//   download ID        the job's final (else newest) checkpoint, or --checkpoint N; resumed with
//                      Range from a .part file, verified against its sha256
//   report ID          an ablation's table as Markdown, CSV or JSON
// Every command returns an exit code of base/exit_codes.h; errors go to stderr, naming the
// command and what the daemon said.
//
// Thread safety: one command at a time (it writes to std::cout and std::cerr).
#ifndef NEEDLERL_CLIENT_JOB_COMMAND_H_
#define NEEDLERL_CLIENT_JOB_COMMAND_H_

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

namespace needlerl::client {

struct JobOptions {
  // Every subcommand's.
  std::string url;         // else $NEEDLERL_URL, else http://127.0.0.1:8080
  std::string token_file;  // else $NEEDLERL_TOKEN_FILE, else the token $NEEDLERL_TOKEN
  bool json = false;       // the API's JSON instead of text for a person
  // submit
  std::string spec_file;  // a file, or "-" for standard input
  bool wait = false;
  bool dry_run = false;
  std::string idempotency_key;  // empty: a random one
  int parallel = 0;             // dry run: workers or Slurm nodes the wall time assumes (0: the
                                // daemon's own)
  // list
  std::string state, kind;
  int64_t parent = 0;
  int limit = 50;
  bool all = false;
  // status, logs, wait, cancel, retry, delete, download, report: the job(s)
  std::vector<int64_t> ids;
  bool follow = false;     // logs
  double timeout_s = 0;    // wait (and submit --wait): 0 waits for as long as it takes
  int64_t checkpoint = 0;  // download: this checkpoint id, not the job's final one
  std::string output;      // download: the file (default: the daemon's name for it)
  bool list_checkpoints = false;
  std::string format = "md";  // report: md, csv or json
};

// Runs `needlerl job <subcommand>` (one of the names above); its exit code.
int RunJobCommand(const std::string& subcommand, const JobOptions& options);

}  // namespace needlerl::client

#endif  // NEEDLERL_CLIENT_JOB_COMMAND_H_
