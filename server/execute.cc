// One claimed job from start to end: gather its inputs (resume checkpoint, prior, episodes log),
// run it with hooks that batch metrics and write checkpoints durably, and record the outcome.
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "server/files.h"
#include "server/heartbeat.h"
#include "server/job_log.h"
#include "server/job_vocab.h"
#include "server/report.h"
#include "server/spec.h"
#include "server/workers.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A failure with a reason class (io_error, invalid_spec, ...) for the job's error.
struct JobFault {
  std::string reason, message;
};

// The bytes of a checkpoint row's file, checked against its recorded sha256.
std::string ReadCheckpoint(const WorkerOptions& options, const CheckpointRow& row) {
  auto bytes = ReadWholeFile(options.data_dir / row.path);
  if (!bytes.ok()) {
    throw JobFault{"io_error", "checkpoint " + std::to_string(row.id) + " file '" + row.path +
                                   "' cannot be read"};
  }
  if (Sha256Hex(*bytes) != row.sha256) {
    throw JobFault{"io_error", "checkpoint " + std::to_string(row.id) + " file '" + row.path +
                                   "' does not match its sha256"};
  }
  return std::move(*bytes);
}

// The checkpoint a spec reference names (Store::ReferencedCheckpoint); the job it is for records
// which, and on what, as an event, and `choice` receives it (CheckpointChoiceJson).
std::string Referenced(Store& store, const WorkerOptions& options, const json& ref,
                       const std::string& what, int64_t for_job, json* choice = nullptr) {
  const bool by_job = ref.contains("job") && ref["job"].is_number_integer();
  if (!by_job && !ref.contains("checkpoint")) {
    throw JobFault{"invalid_spec", what + ": no job or checkpoint named"};
  }
  const std::optional<CheckpointChoice> chosen = store.ReferencedCheckpoint(ref);
  if (!chosen) {
    throw JobFault{"io_error",
                   by_job ? what + ": job " + ref["job"].dump() + " has no checkpoint"
                          : what + ": checkpoint " + ref["checkpoint"].dump() + " is gone"};
  }
  store.AddEvent(for_job, "info", what + ": " + CheckpointChoiceLabel(*chosen));
  if (choice) *choice = CheckpointChoiceJson(*chosen);
  return ReadCheckpoint(options, chosen->row);
}

// The run's inputs; for a target, `prior_choice` receives which prior checkpoint it uses.
learner::RunRequest BuildRequest(Store& store, const WorkerOptions& options, const Claim& claim,
                                 json& prior_choice) {
  learner::RunRequest request;
  request.spec = LearningPart(claim.spec);
  request.episode_log = options.data_dir / "episodes" / (std::to_string(claim.job_id) + ".log");
  fs::create_directories(request.episode_log.parent_path());
  if (auto latest = store.LatestCheckpoint(claim.job_id, false)) {
    request.resume_checkpoint = ReadCheckpoint(options, *latest);
  }
  if (claim.kind == job_kind::kTarget) {
    request.prior_checkpoint =
        Referenced(store, options, claim.spec["prior"], "prior", claim.job_id, &prior_choice);
  }
  if (claim.kind == job_kind::kEval) {
    request.eval_checkpoint = Referenced(store, options, {{"checkpoint", claim.spec["checkpoint"]}},
                                         "checkpoint", claim.job_id);
    request.eval_episodes = claim.spec.value("episodes", 100);
    request.record_episodes = claim.spec.value("record_episodes", 3);
  }
  return request;
}

// What the hooks share with the heartbeat thread that flushes batches and renews the lease.
class RunState {
 public:
  RunState(Store& store, const Claim& claim, const WorkerOptions& options)
      : store_(store), claim_(claim), options_(options) {}

  void AddMetrics(std::span<const learner::MetricPoint> points) {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& p : points) pending_.push_back({p.name, p.step, p.value});
  }
  void SetProgress(int64_t done, int64_t total) {
    std::lock_guard<std::mutex> lock(mu_);
    done_ = done;
    total_ = total;
    dirty_ = true;
  }
  // Writes pending metrics and progress in one transaction; notes a lost fence.
  void Flush() {
    std::vector<MetricRow> batch;
    int64_t done, total;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (pending_.empty() && !dirty_) return;
      batch.swap(pending_);
      done = done_;
      total = total_;
      dirty_ = false;
    }
    if (!store_.WriteProgress(claim_, done, total, batch)) lost_ = true;
  }
  // One heartbeat: the batch so far, then the lease renewed (learning of a cancellation).
  void Beat() {
    try {
      Flush();
      bool cancel = false;
      if (!store_.RenewLease(claim_, options_.lease_s, &cancel)) lost_ = true;
      if (cancel) cancel_ = true;
    } catch (const std::exception&) {
      // The database is busy or failing; the next beat tries again before the lease runs out.
    }
  }
  bool lost() const { return lost_; }
  bool cancelled() const { return cancel_; }
  void MarkLost() { lost_ = true; }

 private:
  Store& store_;
  const Claim& claim_;
  const WorkerOptions& options_;
  std::mutex mu_;
  std::vector<MetricRow> pending_;  // GUARDED_BY(mu_)
  int64_t done_ = 0, total_ = 0;    // GUARDED_BY(mu_)
  bool dirty_ = false;              // GUARDED_BY(mu_)
  std::atomic<bool> lost_{false}, cancel_{false};
};

// Writes the checkpoint file durably, then (metrics up to it first) its row.
void SaveCheckpoint(Store& store, const WorkerOptions& options, const Claim& claim, RunState& state,
                    int64_t step, std::string_view kind, const std::string& bytes) {
  std::string rel = "checkpoints/" + std::to_string(claim.job_id) + "/a" +
                    std::to_string(claim.attempt) + "-" + std::to_string(step) + "-" +
                    std::string(kind) + ".ckpt";
  if (Status s = WriteFileAtomic(options.data_dir / rel, bytes); !s.ok())
    throw JobFault{"io_error", "checkpoint at step " + std::to_string(step) + ": " + s.message()};
  state.Flush();
  if (!store.AddCheckpoint(claim, step, std::string(kind), rel, static_cast<int64_t>(bytes.size()),
                           Sha256Hex(bytes))) {
    state.MarkLost();
    return;
  }
  LogCheckpoint(claim, step, kind);
  // A job keeps a bounded number of periodic checkpoints (and its best and final ones).
  std::error_code ec;
  for (const std::string& old : store.PruneCheckpoints(claim.job_id, options.keep_checkpoints)) {
    fs::remove(options.data_dir / old, ec);
  }
}

void RunAblationReport(Store& store, const Claim& claim) {
  JobFilter filter;
  filter.parent_id = claim.job_id;
  filter.limit = 10000;
  json report = AblationReport(store.List(filter));
  int succeeded = 0;
  for (const auto& [name, row] : report["variants"].items())
    succeeded += row["succeeded"].get<int>();
  if (succeeded == 0) {
    FinishJob(store, claim, Ending::kFailed, report, "internal", "no run of the study succeeded");
  } else {
    FinishJob(store, claim, Ending::kSucceeded, report);
  }
}

void RunLearning(Store& store, JobRunner& runner, const WorkerOptions& options, const Claim& claim,
                 const std::atomic<bool>& shutdown) {
  json prior_choice;
  learner::RunRequest request = BuildRequest(store, options, claim, prior_choice);
  RunState state(store, claim, options);
  learner::RunHooks hooks;
  hooks.on_metrics = [&](std::span<const learner::MetricPoint> p) { state.AddMetrics(p); };
  hooks.on_progress = [&](int64_t done, int64_t total) { state.SetProgress(done, total); };
  hooks.on_checkpoint = [&](int64_t step, std::string_view kind, const std::string& bytes) {
    SaveCheckpoint(store, options, claim, state, step, kind, bytes);
  };
  hooks.should_stop = [&] { return shutdown || state.cancelled() || state.lost(); };
  hooks.update_threads = [&] { return UpdateThreads(options); };
  hooks.on_recorded_episode = [&](const json& episode) {
    if (!store.AddRecording(claim, episode.dump())) state.MarkLost();
  };
  learner::RunResult result;
  {
    // Stopped (on the way out of this block, also by an exception) before the last flush.
    Heartbeat heartbeat(options.flush_every, [&] { state.Beat(); });
    result = runner.Run(request, hooks);
  }
  state.Flush();
  if (state.lost()) return;  // another attempt owns the job now; record nothing
  switch (result.outcome) {
    case learner::RunOutcome::kSucceeded:
      if (!prior_choice.is_null() && result.result.is_object()) {
        result.result["prior_checkpoint"] = prior_choice;
      }
      FinishJob(store, claim, Ending::kSucceeded, result.result);
      break;
    case learner::RunOutcome::kFailed:
      FinishJob(store, claim, Ending::kFailed, result.result,
                result.error_reason.empty() ? "internal" : result.error_reason,
                result.error_message);
      break;
    case learner::RunOutcome::kStopped:
      if (state.cancelled()) {
        FinishJob(store, claim, Ending::kCancelled, nullptr, "cancelled", "cancelled by request");
      } else {
        FinishJob(store, claim, Ending::kRequeued);
      }
      break;
  }
}

}  // namespace

void ExecuteClaim(Store& store, JobRunner& runner, const WorkerOptions& options, const Claim& claim,
                  const std::atomic<bool>& shutdown) {
  try {
    if (claim.kind == job_kind::kAblation) {
      RunAblationReport(store, claim);
    } else {
      RunLearning(store, runner, options, claim, shutdown);
    }
  } catch (const JobFault& fault) {
    FinishJob(store, claim, Ending::kFailed, nullptr, fault.reason, fault.message);
  } catch (const std::exception& e) {
    FinishJob(store, claim, Ending::kFailed, nullptr, "internal", e.what());
  }
}

}  // namespace needlerl::server
