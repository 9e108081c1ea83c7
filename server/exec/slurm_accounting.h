// How a Slurm job ended, read back from Slurm: `sacct` where accounting is enabled, else
// `scontrol show job -o` (which knows a job until MinJobAge after its end), and what the
// executor makes of it (slurm_executor.h).
//
// Thread safety: plain functions on their arguments.
#ifndef NEEDLERL_SERVER_SLURM_ACCOUNTING_H_
#define NEEDLERL_SERVER_SLURM_ACCOUNTING_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "base/exit_codes.h"

namespace needlerl::server {

// The exit status of a batch step that was stopped by a signal (a preemption's grace, the
// --signal lead of a time limit, scancel), checkpointed and reported: "requeue me" (EX_TEMPFAIL).
inline constexpr int kExitInterrupted = exit_code::kTryAgain;
// The exit status of a batch step whose job was cancelled through the daemon.
inline constexpr int kExitCancelled = exit_code::kJobCancelled;

// One Slurm job as Slurm's accounting (or controller) saw it.
struct SlurmFinal {
  std::string slurm_id, name, state;  // state without a reason suffix ("CANCELLED by 0")
  std::optional<int> exit_code;       // the batch script's exit status
  int signal = 0;                     // the signal that ended it, 0 if none
  std::string node;
  std::optional<double> elapsed_s;
  std::optional<int64_t> max_rss_bytes;  // the peak over its steps, when accounting knows it
  std::string stdout_path;               // scontrol only
};

// `sacct --parsable2 --noheader -o JobID,JobName,State,ExitCode,NodeList,Elapsed,MaxRSS`, by
// Slurm job id; the steps' lines (1234.batch, 1234.extern) give their MaxRSS to their job's.
std::map<std::string, SlurmFinal> ParseSacct(const std::string& out);
// One `scontrol show job -o ID` line (KEY=VALUE words); nothing if it names no job.
std::optional<SlurmFinal> ParseScontrolJob(const std::string& out);
// Slurm durations: [D-]HH:MM:SS[.mmm], MM:SS, or a number of minutes; nothing if malformed.
std::optional<double> ParseSlurmDuration(const std::string& text);
// Slurm sizes: 1234, 1234K, 12M, 1.5G (binary units); nothing if malformed or empty.
std::optional<int64_t> ParseSlurmBytes(const std::string& text);
// The resident size in slurmstepd's "exceeded memory limit (RSS > LIMIT), being killed" line
// in a step's output (memory enforced by jobacct_gather's OverMemoryKill, where Slurm records
// the job as FAILED), the largest if several; nothing if the output has none.
std::optional<int64_t> MemoryKillRss(const std::string& output);

// What a Slurm job's end means for its needlerl attempt.
enum class SlurmEnd {
  kInterrupted,  // preempted, timed out, its node failed, or the step exited "requeue me"
  kOutOfMemory,  // over its --mem
  kLost,         // anything else that ended without the step reporting: it uses an attempt
};
// `memory_killed`: the step's output says slurmstepd killed it for its memory.
SlurmEnd ClassifySlurmEnd(const SlurmFinal& final, bool memory_killed);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SLURM_ACCOUNTING_H_
