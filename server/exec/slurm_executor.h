// The Slurm executor: every runnable job is claimed by the daemon and submitted with sbatch; its
// batch step (`needlerl work`) pulls the spec and reports over the HTTP API (http_work.cc).
//
// Each submission is tagged with the daemon's id, the job id and the attempt, in both the Slurm
// job name (needlerl-<daemon>-j<job>-a<attempt>) and its comment. A reconciliation pass matches
// squeue's listing (of the submitting user's jobs only, at --slurm-poll) to the running jobs by
// that tag, never by Slurm job id alone (a restarted controller can lose or reuse ids). A Slurm
// job of ours that squeue lists as ended is looked up once in sacct (its state, exit code, node,
// elapsed time and peak memory), or, where Slurm's accounting is disabled, in `scontrol show job`
// (which knows it until MinJobAge); each is recorded as one of the job's Slurm runs
// (result.slurm). Then, for a job whose step did not report its end:
//   - preempted, timed out, node failed, or exited kExitInterrupted (the step checkpointed on
//     its --signal): queued again without using an attempt (JobQueue::Interrupt);
//   - out of memory (Slurm's OUT_OF_MEMORY, or slurmstepd's memory-kill line in the step's
//     output): failed as out_of_memory with its peak RSS;
//   - vanished, or ended any other way: queued again (at-least-once) and failed as worker_lost
//     once out of attempts;
//   - a job still pending in Slurm has its lease renewed by the daemon; a running step renews it
//     itself, and one that stops doing so is scancelled and requeued;
//   - a job whose cancellation was requested is scancelled and recorded as cancelled;
//   - a tagged Slurm job that no running attempt owns is scancelled: at once for a cancelled or
//     deleted job, after stale_grace for an older attempt of a requeued one.
// The children of one ablation that become runnable together (its runs, once its prior has
// succeeded) go in as one job array, `--array=0-<N-1>[%<array_parallel>]`, each task tagged by
// its index in the array's comment. Ablation parents only summarise their children, so they run
// in the daemon.
//
// Thread safety: Start/Wake/Stop and the accessors may be called from any thread; the passes
// run on one thread of the executor's own (or on the caller's, with ReconcileOnce, in tests).
#ifndef NEEDLERL_SERVER_SLURM_EXECUTOR_H_
#define NEEDLERL_SERVER_SLURM_EXECUTOR_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "server/common/wake_loop.h"
#include "server/exec/executor.h"
#include "server/exec/slurm_accounting.h"
#include "server/jobs/runner.h"
#include "server/store/store.h"

namespace needlerl::server {

// What a command printed and how it ended; exit_code is 127 when it could not be started and
// -1 when it was killed for running past its time.
struct CommandResult {
  int exit_code = 0;
  std::string out, err;
};
// Runs argv (argv[0] looked up in PATH) with `input` on its stdin, in this process's environment.
using CommandRunner =
    std::function<CommandResult(const std::vector<std::string>& argv, const std::string& input)>;
CommandResult RunCommand(const std::vector<std::string>& argv, const std::string& input);

struct SlurmOptions {
  std::string daemon_id;      // persisted in the data directory (daemon_id)
  std::string server_url;     // what batch steps connect to, e.g. http://head:8080
  std::string needlerl_path;  // the binary the batch step runs
  std::string token_file;     // handed to the step; empty: NEEDLERL_TOKEN is exported instead
  std::string partition;      // empty: the cluster's default
  int cpus_per_job = 1;
  std::string sbatch = "sbatch", squeue = "squeue", scancel = "scancel";
  std::string sacct = "sacct", scontrol = "scontrol";
  std::string user;  // squeue -u; empty: the daemon's own user
  // Passed to sbatch when not empty: --time, --mem, --account, --qos.
  std::string time_limit, mem, account, qos;
  // sbatch --signal=B:USR1@<lead>: the step checkpoints and exits kExitInterrupted this long
  // before its time limit (Slurm may signal up to a minute earlier); 0: no --signal.
  int signal_lead_s = 90;
  std::string batch_template;      // the script (see RenderBatchScript); empty: the built-in one
  std::filesystem::path data_dir;  // ablation reports; the default log directory
  std::filesystem::path log_dir;   // the steps' output files; empty: DATA/slurm
  double pending_lease_s = 120;    // lease while a job waits in Slurm's queue or starts
  // Reconciliation period. A submission or a step's end wakes a pass at once; the poll only
  // bounds how late a lost Slurm job is noticed. Must be well under pending_lease_s.
  std::chrono::milliseconds poll{30000};
  int max_submitted = 256;  // Slurm jobs in flight at once (--slurm-max-in-flight)
  int array_parallel = 0;   // a job array's tasks running at once (%M); 0: no limit
  // After a failed sbatch, submissions pause for this long, doubled per further failure (at most
  // five minutes), so that a short controller outage does not use up every queued job's attempts.
  std::chrono::milliseconds sbatch_backoff{5000};
  // How long a Slurm job of a requeued attempt may live on before it is scancelled.
  std::chrono::milliseconds stale_grace{30000};
};

// A job's tag, as written into the Slurm job name and comment.
struct SlurmTag {
  std::string daemon_id;
  int64_t job_id = 0;
  int attempt = 0;
  bool operator==(const SlurmTag&) const = default;
};
std::string SlurmJobName(const SlurmTag& tag);
std::string SlurmComment(const SlurmTag& tag);
// Reads a tag back from a job name or a comment; nothing if it is not one of ours.
std::optional<SlurmTag> ParseSlurmTag(const std::string& text);

// One line of `squeue -h -o %i|%j|%T|%k`.
struct SlurmJob {
  std::string slurm_id, name, state, comment;
};
std::vector<SlurmJob> ParseSqueue(const std::string& out);
// Slurm states in which the job may still run (pending, running, configuring, suspended, ...).
bool SlurmStateAlive(const std::string& state);

// The tag of one squeue line: from its comment or name, or for a task of a job array (Slurm id
// "<array id>_<index>") the index-th entry of its comment "needlerl daemon=<id>
// array=<job>:<attempt>,...". Nothing if it is not one of needlerl's.
std::optional<SlurmTag> SlurmTagOf(const SlurmJob& job);

// Fills {{NEEDLERL}}, {{SERVER_URL}}, {{JOB_ID}}, {{ATTEMPT}}, {{TOKEN_ARGS}}, {{LOG_DIR}},
// {{JOB_NAME}} in `script` (command-line values are shell-quoted).
std::string RenderBatchScript(const std::string& script, const SlurmOptions& options,
                              const SlurmTag& tag);
// The same with the job-specific fields given as shell text: a job array's script picks its
// job and attempt by $SLURM_ARRAY_TASK_ID.
struct BatchFields {
  std::string job_id, attempt, job_name;
};
std::string RenderBatchScript(const std::string& script, const SlurmOptions& options,
                              const BatchFields& fields);
extern const char* const kDefaultBatchTemplate;
// sbatch's command line for one submission (the script goes to its stdin).
std::vector<std::string> SbatchArgs(const SlurmOptions& options, const SlurmTag& tag);
// The name of the effective user, for squeue -u.
std::string CurrentUser();

class SlurmExecutor : public Executor {
 public:
  SlurmExecutor(Store& store, SlurmOptions options, CommandRunner run = RunCommand);
  ~SlurmExecutor() override;
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  void Start() override;
  void Wake() override;
  // Ends the reconciliation thread; Slurm jobs keep running and are adopted on the next start.
  void Stop() override;
  int size() const override { return options_.max_submitted; }
  int busy() const override { return busy_; }
  int workers() const override { return busy_; }
  std::string name() const override { return "slurm"; }

  // One pass: list the Slurm jobs, reconcile the running jobs with them, submit runnable jobs.
  // Returns false when squeue failed (nothing was reconciled or submitted).
  bool ReconcileOnce();
  // The lease owner of every claim this daemon makes ("slurm:<daemon id>").
  const std::string& owner() const { return owner_; }

 private:
  void Loop();
  std::optional<std::vector<SlurmJob>> ListSlurmJobs();
  // How the ended Slurm jobs among `listed` that are ours ended (sacct, else scontrol), by Slurm
  // id; each is looked up once, and recorded as a Slurm run of its job.
  std::map<std::string, SlurmFinal> LookUpEnded(const std::vector<SlurmJob>& listed);
  std::map<std::string, SlurmFinal> Sacct(const std::vector<std::string>& ids);
  SlurmFinal Scontrol(const SlurmJob& job);
  // Ends the attempt of `claim` whose Slurm job `sj` ended without the step reporting.
  void EndUnreported(const Claim& claim, const SlurmJob& sj, const SlurmFinal* final);
  void RecordRun(const SlurmTag& tag, const SlurmJob& sj);
  // This daemon's Slurm jobs by (job id, attempt).
  using SlurmKey = std::pair<int64_t, int>;
  // Scancels the live ones of `ours` that no attempt in `claimed` (running, ours) owns.
  void ScancelUnowned(const std::map<SlurmKey, const SlurmJob*>& ours,
                      const std::set<SlurmKey>& claimed);
  // Matches the running jobs this daemon claimed to `listed` and ends, renews or requeues each.
  void Reconcile(const std::vector<SlurmJob>& listed);
  // The Slurm jobs of `listed` tagged with this daemon's id; of two with one tag, a live one.
  std::map<SlurmKey, const SlurmJob*> Ours(const std::vector<SlurmJob>& listed) const;
  // Reconciles one running attempt (`claim` of `job`) with its Slurm job `sj` (nullptr if squeue
  // lists none) and `ended`, the ended jobs' finals: cancels, ends, abandons or renews it. True
  // while it still runs or waits in Slurm (it counts as busy).
  bool ReconcileAttempt(const Job& job, const Claim& claim, const SlurmJob* sj,
                        const std::map<std::string, SlurmFinal>& ended, double now);
  void SubmitRunnable();
  // One sbatch for the claims: a single job, or a job array of siblings that became ready
  // together. False when sbatch failed (each claim then uses up its attempt).
  bool Submit(const std::vector<Claim>& claims);
  void Scancel(const std::string& slurm_id);

  Store& store_;
  SlurmOptions options_;
  CommandRunner run_;
  std::string owner_;
  std::string user_;  // squeue -u
  std::atomic<int> busy_{0};
  int sbatch_failures_ = 0;                               // consecutive; pass thread only
  std::chrono::steady_clock::time_point submit_after_{};  // pass thread only
  bool sacct_disabled_ = false;                           // pass thread only
  std::map<std::string, std::string> run_states_;  // Slurm id → state recorded; pass thread only
  std::map<std::string, SlurmFinal> ended_;        // looked up, by Slurm id; pass thread only
  // Slurm id → when it was first seen running for a requeued attempt; pass thread only.
  std::map<std::string, std::chrono::steady_clock::time_point> stale_since_;
  WakeLoop loop_;
  std::thread thread_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SLURM_EXECUTOR_H_
