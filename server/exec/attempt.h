// One attempt of a job, from its claim to its recorded end, written once for every transport:
//
//   ResolveInputs    the store → what the run needs: the learning spec, the checkpoint it resumes
//                    from, a target's prior (chosen by its reference), an evaluation's checkpoint
//   MakeRequest      those inputs → a learner::RunRequest, each checkpoint fetched by the caller
//                    (read from DATA, or downloaded) and checked against its sha256
//   RunAttempt       runs the request with hooks that batch progress and metrics to the channel
//                    (which renews the lease and learns of a cancellation), hand it checkpoints
//                    and recordings, stop the run when asked, and end with channel.Finish
//   AttemptChannel   where the attempt's reports go:
//                      StoreChannel  the store itself: a local worker (server/exec/execute.cc), and
//                                    the daemon's side of the worker protocol (http_work.cc)
//                      the daemon over HTTP: the Slurm batch step (server/cli/work.cc)
//
// So a local worker, `needlerl run` and a Slurm batch step take the same inputs, checkpoint to
// the same paths (server/common/data_paths.h), and map an outcome to the same store call.
// An ablation is never an attempt: the queue summarises it (ClaimRunnable, job_service.h).
//
// Thread safety: RunAttempt calls the channel's Report from its heartbeat thread and from the
// calling thread (before a checkpoint), one call at a time; everything else from the calling
// thread.
#ifndef NEEDLERL_SERVER_ATTEMPT_H_
#define NEEDLERL_SERVER_ATTEMPT_H_

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "server/jobs/runner.h"
#include "server/store/store.h"

namespace needlerl::server {

// What a claimed attempt runs on.
struct AttemptInputs {
  nlohmann::json spec;                  // the learning part (LearningPart)
  std::optional<CheckpointRow> resume;  // the job's newest checkpoint, for an exact resume
  std::optional<CheckpointRow> prior;   // a target's prior checkpoint
  std::optional<CheckpointRow> eval;    // an evaluation's checkpoint
  int eval_episodes = 0, record_episodes = 0;
};
// The inputs of `claim`'s attempt; a target's choice of prior checkpoint goes to its events.
// An error (invalid_spec: the reference names nothing; io_error: its checkpoint is gone) is the
// job's failure.
Result<AttemptInputs> ResolveInputs(Store& store, const Claim& claim);
// The inputs as the worker protocol's /start answers them (checkpoints as {id, job_id, step,
// kind, bytes, sha256}), and back.
nlohmann::json InputsJson(const AttemptInputs& inputs);
AttemptInputs InputsFromJson(const nlohmann::json& start);

// A checkpoint's bytes for the run (from DATA, or downloaded), or why there are none.
using CheckpointFetch = std::function<Result<std::string>(const CheckpointRow& row)>;
// The run's request; the episode log lives at `episode_log`. The first failed fetch is the error.
Result<learner::RunRequest> MakeRequest(const AttemptInputs& inputs, const CheckpointFetch& fetch,
                                        const std::filesystem::path& episode_log);
// The bytes of a checkpoint file under `data_dir`, checked against the row's sha256 (io_error).
Result<std::string> ReadCheckpointFile(const std::filesystem::path& data_dir,
                                       const CheckpointRow& row);

// How a run ended, as the store records it.
struct AttemptOutcome {
  enum class Kind { kSucceeded, kFailed, kStopped };
  Kind kind = Kind::kFailed;
  nlohmann::json result;  // succeeded (and failed, when the run has one)
  // Failed: the job's error_reason is its code, its error_message its message. OK otherwise.
  Status error;
};
// A run's end; a failure keeps its code when a run fails with it (RunFailureCode), its field
// folded into the message.
AttemptOutcome OutcomeOf(const learner::RunResult& result);
// A failure with `error` (its code and message) as it is.
AttemptOutcome FailedOutcome(Status error);
// `code` when a run's failure is recorded with it (invalid_spec, diverged, io_error,
// checkpoint_corrupt); internal for any other.
ErrorCode RunFailureCode(ErrorCode code);
// {"outcome": "succeeded"|"failed"|"stopped", "result", "reason", "message"} (/finish's body),
// and back: an invalid_body error naming the field (an unknown outcome, a reason or message that
// is not a string); a reason a run does not fail with becomes internal (RunFailureCode).
nlohmann::json OutcomeJson(const AttemptOutcome& outcome);
Result<AttemptOutcome> OutcomeFromJson(const nlohmann::json& body);

class AttemptChannel {
 public:
  struct Answer {
    bool held = true;     // false: the claim is lost (another attempt owns the job)
    bool cancel = false;  // a cancellation was requested
  };
  // Steps done of the total, and the metric points since the last report.
  struct Progress {
    int64_t done = 0, total = 0;
    std::vector<MetricRow> metrics;
  };
  virtual ~AttemptChannel() = default;
  // Renews the lease, after recording `progress` when the run has reported any since the last
  // call (without, a heartbeat only: a job's submitted total stands until the run reports).
  virtual Answer Report(const std::optional<Progress>& progress) = 0;
  // A checkpoint (kind "latest" or "final"), durable before it is recorded. lease_lost when the
  // claim is lost; another error (io_error: it cannot be stored) fails the run.
  virtual Status Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) = 0;
  // A recorded episode (the sim's recording JSON); false when the claim is lost.
  virtual bool Record(const nlohmann::json& episode) = 0;
  // Records the end; the job's state after it, or nothing when the claim is lost.
  virtual std::optional<std::string> Finish(const AttemptOutcome& outcome) = 0;
  // A write of the attempt failed for want of storage (`fault`, IsStorageFault): waits until
  // the storage may take it (true: try again) or until `stop` says to give up (false). This one
  // waits a second (a channel without a view of its storage: the batch step's own disk).
  virtual bool WaitForStorage(const Status& fault, const std::function<bool()>& stop);
};

// The store as a channel, for one claim.
class StoreChannel : public AttemptChannel {
 public:
  // What a stopped run without a cancellation means: a daemon shutting down gives the attempt
  // back (kRequeue); a batch step stopped by a signal (a time limit, a preemption) was
  // interrupted (kInterrupt: the next submission is the next attempt, not counted).
  enum class OnStop { kRequeue, kInterrupt };
  struct Options {
    std::filesystem::path data_dir;
    double lease_s = 15;
    size_t keep_checkpoints = 5;  // periodic checkpoints kept per job (PruneCheckpoints)
    OnStop on_stop = OnStop::kRequeue;
  };
  StoreChannel(Store& store, Claim claim, Options options);
  // Ends a wait still counted (an attempt given up while waiting, a worker protocol request).
  ~StoreChannel() override;

  Answer Report(const std::optional<Progress>& progress) override;
  Status Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) override;
  // The same with the bytes' sha256 already known (the worker protocol checked it on receipt).
  Status Checkpoint(int64_t step, std::string_view kind, const std::string& bytes,
                    const std::string& sha256);
  bool Record(const nlohmann::json& episode) override;
  std::optional<std::string> Finish(const AttemptOutcome& outcome) override;
  // Marks the job as waiting (StorageHealth::BeginWait: its lease is not recovered meanwhile)
  // and waits for a probe of the data directory to pass.
  bool WaitForStorage(const Status& fault, const std::function<bool()>& stop) override;

 private:
  // Calls `write` (a store call); a storage fault it throws (DbError) marks the job as
  // waiting and is thrown on; a lease renewal that got through ends the wait.
  template <typename Write>
  auto Guarded(Write write, bool renews) -> decltype(write());
  void BeginWait();
  std::optional<std::string> FinishOnce(const AttemptOutcome& outcome);

  Store& store_;
  const Claim claim_;
  const Options options_;
  std::mutex wait_mu_;
  bool waiting_ = false;  // GUARDED_BY(wait_mu_): counted in StorageHealth's waiting()
};

struct AttemptRunOptions {
  std::chrono::milliseconds heartbeat{500};  // how often progress is reported
  std::function<bool()> stop;                // a shutdown or a signal: checkpoint and stop
  std::function<int()> update_threads;       // may be empty (the runner's default)
};
struct AttemptEnd {
  AttemptOutcome outcome;
  std::optional<std::string> state;  // the job's state after Finish; nothing: the claim was lost
};
// Runs `request` through `runner`, reporting to `channel`, and records its end there. A
// checkpoint the channel cannot store stops the run and is its failure; an exception escaping
// the runner (a bug) is recorded as an internal failure. A write that fails for want of storage
// (a full or read-only disk) is not a failure: the run waits at it (channel.WaitForStorage),
// keeping the metrics not yet stored, and goes on once the storage takes writes; a stop while
// it waits leaves the job to the next start (it is requeued from its last checkpoint).
AttemptEnd RunAttempt(JobRunner& runner, const learner::RunRequest& request,
                      AttemptChannel& channel, const AttemptRunOptions& options);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_ATTEMPT_H_
