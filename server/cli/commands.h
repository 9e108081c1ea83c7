// The needlerl subcommands that the server library implements. main.cc parses the command line
// (CLI11) into these option structs and calls one function; each returns a process exit code.
#ifndef NEEDLERL_SERVER_COMMANDS_H_
#define NEEDLERL_SERVER_COMMANDS_H_

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "base/exit_codes.h"

namespace needlerl::server {

// The exit code of a configuration error (base/exit_codes.h's, sysexits.h's EX_CONFIG): an
// unreadable token, a data directory or database that cannot be used. Retrying cannot help, so
// the systemd unit does not restart on it (RestartPreventExitStatus=2 78, with usage errors).
constexpr int kExitConfig = exit_code::kConfig;

struct ServeOptions {
  std::string listen = "127.0.0.1:8080";  // host:port
  std::string data_dir;                   // SQLite DB, checkpoints/, episodes/; empty: the
                                          // default of the install (install_paths.h)
  int workers = 0;                        // 0: one per core
  int threads_per_job = 0;                // threads of each job's TD3 updates; 0: the cores
                                          // shared by the running jobs (WorkerOptions)
  int worker_nice = 10;                   // nice value of training threads (WorkerOptions)
  std::string token_file;                 // bearer token; NEEDLERL_TOKEN also works
  std::string web_dir;                    // static dashboard files; empty: the installed ones
                                          // (install_paths.h), else none (a warning)
  std::string executor = "local";         // "local" or "slurm"
  std::string slurm_partition;            // empty: the cluster's default
  int slurm_cpus_per_job = 1;
  // The URL batch steps reach the daemon at; empty: http://<listen host, or this host's name
  // when listening on all addresses>:<port>.
  std::string slurm_server_url;
  std::string slurm_template;  // batch script template file; empty: the built-in one
  // The Slurm tools; empty: $NEEDLERL_SBATCH / $NEEDLERL_SQUEUE / $NEEDLERL_SCANCEL, else PATH.
  std::string sbatch, squeue, scancel;
  // Reconciliation period: --slurm-poll seconds, or the older --slurm-poll-ms.
  double slurm_poll_s = 0;
  int slurm_poll_ms = 30000;
  // sbatch --time, --mem, --account, --qos for every job; empty: the cluster's defaults.
  std::string slurm_time, slurm_mem, slurm_account, slurm_qos;
  int slurm_signal_lead_s = 90;   // --signal=B:USR1@<lead>; 0: none
  int slurm_max_in_flight = 256;  // Slurm jobs pending or running at once
  int slurm_array_parallel = 0;   // a job array's tasks running at once (%M); 0: no limit
  // Origins (scheme://host[:port], or *) whose pages may change state besides the daemon's own.
  std::vector<std::string> allow_origin;
  // Host names the daemon answers to besides IP addresses and localhost (DNS-rebinding defence).
  std::vector<std::string> server_name;
  int max_queued = 1000;  // waiting or queued jobs; a submission beyond is answered 429
  // Event streams open at once, and from one client; beyond, 503 with Retry-After.
  int max_streams = 256;
  int max_streams_per_client = 32;
  // Seconds a client has for a request's line and headers, from its first byte.
  double header_timeout_s = 10;
  // Behind a reverse proxy: a client is the last address of X-Forwarded-For (the one the proxy
  // added), for the per-client stream cap and the access log; without it, the peer address.
  bool trust_proxy = false;
  // The daemon's log on stderr (server/common/log.h): the lowest level written (trace, debug, info,
  // warn, error, off) and the line format (text, json). main.cc checks the names.
  std::string log_level = "info";
  std::string log_format = "text";
};
// The daemon (serve.h's ServeWith with the in-process learner); its exit codes are ServeWith's.
int Serve(const ServeOptions& options);

struct RunOptions {
  std::string spec_path;
  std::string out_dir = "run";
  int threads = 0;  // threads of the TD3 updates (0: every core)
};
int RunForeground(const RunOptions& options);

struct EvalOptions {
  std::string checkpoint_path;
  int episodes = 100;
};
int EvalCheckpoint(const EvalOptions& options);

struct WorkOptions {
  std::string server_url;
  int64_t job_id = 0;
  std::string token_file;  // else NEEDLERL_TOKEN
  int attempt = 0;         // the attempt the batch job was submitted for; 0: $NEEDLERL_ATTEMPT or
                           // whichever attempt holds the job
};
int Work(const WorkOptions& options);

// `needlerl export-study`: an ablation of a daemon's store (opened read-only) as a study
// directory (server/study/study_export.h).
struct ExportStudyOptions {
  std::string data_dir;  // empty: the default of the install (install_paths.h)
  int64_t job_id = 0;
  std::string out_dir;
};
int ExportStudyCommand(const ExportStudyOptions& options);

// `needlerl report`: the paper's Fig. 4 (SVG) and table.md from a study directory alone.
struct StudyReportOptions {
  std::string study_dir;
  std::string out_dir;
};
int StudyReportCommand(const StudyReportOptions& options);

// `needlerl bench server`: JSON object on `out`.
int RunBench(std::ostream& out);

// Versions of SQLite, cpp-httplib, nlohmann-json, spdlog and OpenSSL this build uses.
std::string SqliteVersion();
std::string HttplibVersion();
std::string JsonVersion();
std::string SpdlogVersion();
std::string OpensslVersion();

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_COMMANDS_H_
