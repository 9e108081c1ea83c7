// One attempt of a job over any transport (attempt.h).
#include "server/attempt.h"

#include <atomic>
#include <mutex>
#include <utility>

#include "server/data_paths.h"
#include "server/files.h"
#include "server/heartbeat.h"
#include "server/job_log.h"
#include "server/job_service.h"
#include "server/job_vocab.h"
#include "server/spec.h"

namespace needlerl::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The checkpoint a spec reference names (ReferencedCheckpoint, job_service.h); the job it is for
// records which, and on what, as an event.
Result<CheckpointRow> Referenced(Store& store, const json& ref, const std::string& what,
                                 int64_t for_job) {
  const bool by_job = ref.contains("job") && ref["job"].is_number_integer();
  if (!by_job && !ref.contains("checkpoint")) {
    return InvalidSpecError(what, what + ": no job or checkpoint named");
  }
  const std::optional<CheckpointChoice> chosen = ReferencedCheckpoint(store, ref);
  if (!chosen) {
    return IoError(by_job ? what + ": job " + ref["job"].dump() + " has no checkpoint"
                          : what + ": checkpoint " + ref["checkpoint"].dump() + " is gone");
  }
  store.AddEvent(for_job, "info", what + ": " + CheckpointChoiceLabel(*chosen));
  return chosen->row;
}

json RowJson(const std::optional<CheckpointRow>& row) {
  return row ? CheckpointRowJson(*row) : json(nullptr);
}

std::optional<CheckpointRow> RowFromJson(const json& j) {
  if (!j.is_object()) return std::nullopt;
  CheckpointRow row;
  row.id = j.at("id");
  row.job_id = j.value("job_id", int64_t{0});
  row.step = j.value("step", int64_t{0});
  row.kind = j.value("kind", "");
  row.bytes = j.value("bytes", int64_t{0});
  row.sha256 = j.at("sha256");
  return row;
}

// The reasons a run's failure is recorded with (codes of base/status.h); anything else is
// recorded as internal.
std::string KnownReason(const std::string& reason) {
  for (ErrorCode known : {ErrorCode::kInvalidSpec, ErrorCode::kDiverged, ErrorCode::kIoError}) {
    if (reason == CodeName(known)) return reason;
  }
  return std::string(CodeName(ErrorCode::kInternal));
}

}  // namespace

Result<AttemptInputs> ResolveInputs(Store& store, const Claim& claim) {
  if (claim.kind == job_kind::kAblation) {
    return InternalError("an ablation is summarised by the queue, not run");
  }
  AttemptInputs in;
  in.spec = LearningPart(claim.spec);
  in.resume = store.LatestCheckpoint(claim.job_id, false);
  if (claim.kind == job_kind::kTarget) {
    Result<CheckpointRow> prior = Referenced(store, claim.spec["prior"], "prior", claim.job_id);
    if (!prior.ok()) return prior.status();
    in.prior = *prior;
  }
  if (claim.kind == job_kind::kEval) {
    Result<CheckpointRow> eval =
        Referenced(store, {{"checkpoint", claim.spec["checkpoint"]}}, "checkpoint", claim.job_id);
    if (!eval.ok()) return eval.status();
    in.eval = *eval;
    in.eval_episodes = claim.spec.value("episodes", kDefaultEvalEpisodes);
    in.record_episodes = claim.spec.value("record_episodes", kDefaultRecordEpisodes);
  }
  return in;
}

json InputsJson(const AttemptInputs& inputs) {
  return {{"spec", inputs.spec},
          {"resume", RowJson(inputs.resume)},
          {"prior", RowJson(inputs.prior)},
          {"eval", RowJson(inputs.eval)},
          {"eval_episodes", inputs.eval_episodes},
          {"record_episodes", inputs.record_episodes}};
}

AttemptInputs InputsFromJson(const json& start) {
  AttemptInputs in;
  in.spec = start.at("spec");
  in.resume = RowFromJson(start.value("resume", json()));
  in.prior = RowFromJson(start.value("prior", json()));
  in.eval = RowFromJson(start.value("eval", json()));
  in.eval_episodes = start.value("eval_episodes", kDefaultEvalEpisodes);
  in.record_episodes = start.value("record_episodes", kDefaultRecordEpisodes);
  return in;
}

Result<learner::RunRequest> MakeRequest(const AttemptInputs& inputs, const CheckpointFetch& fetch,
                                        const fs::path& episode_log) {
  learner::RunRequest request;
  request.spec = inputs.spec;
  request.episode_log = episode_log;
  for (auto [row, bytes] : {std::pair{&inputs.resume, &request.resume_checkpoint},
                            std::pair{&inputs.prior, &request.prior_checkpoint},
                            std::pair{&inputs.eval, &request.eval_checkpoint}}) {
    if (!*row) continue;
    Result<std::string> fetched = fetch(**row);
    if (!fetched.ok()) return fetched.status();
    *bytes = std::move(*fetched);
  }
  if (inputs.eval) {
    request.eval_episodes = inputs.eval_episodes;
    request.record_episodes = inputs.record_episodes;
  }
  return request;
}

Result<std::string> ReadCheckpointFile(const fs::path& data_dir, const CheckpointRow& row) {
  Result<std::string> bytes = ReadWholeFile(data_dir / row.path);
  const std::string what = "checkpoint " + std::to_string(row.id) + " file '" + row.path + "'";
  if (!bytes.ok()) return IoError(what + " cannot be read");
  if (Sha256Hex(*bytes) != row.sha256) return IoError(what + " does not match its sha256");
  return bytes;
}

AttemptOutcome OutcomeOf(const learner::RunResult& result) {
  switch (result.outcome) {
    case learner::RunOutcome::kSucceeded:
      return {AttemptOutcome::Kind::kSucceeded, result.result, "", ""};
    case learner::RunOutcome::kFailed:
      return {AttemptOutcome::Kind::kFailed, result.result, KnownReason(result.error_reason),
              result.error_message};
    case learner::RunOutcome::kStopped:
      break;
  }
  return {AttemptOutcome::Kind::kStopped, nullptr, "", ""};
}

AttemptOutcome FailedOutcome(const Status& error) {
  return {AttemptOutcome::Kind::kFailed, nullptr, std::string(error.code_name()), error.message()};
}

json OutcomeJson(const AttemptOutcome& outcome) {
  switch (outcome.kind) {
    case AttemptOutcome::Kind::kSucceeded:
      return {{"outcome", "succeeded"}, {"result", outcome.result}};
    case AttemptOutcome::Kind::kFailed:
      return {{"outcome", "failed"},
              {"result", outcome.result},
              {"reason", outcome.reason},
              {"message", outcome.message}};
    case AttemptOutcome::Kind::kStopped:
      break;
  }
  return {{"outcome", "stopped"}};
}

std::optional<AttemptOutcome> OutcomeFromJson(const json& body) {
  const std::string outcome = body.value("outcome", "");
  if (outcome == "succeeded") {
    return AttemptOutcome{AttemptOutcome::Kind::kSucceeded, body.value("result", json()), "", ""};
  }
  if (outcome == "failed") {
    return AttemptOutcome{AttemptOutcome::Kind::kFailed, body.value("result", json()),
                          KnownReason(body.value("reason", "internal")),
                          body.value("message", std::string("the batch step failed"))};
  }
  if (outcome == "stopped") return AttemptOutcome{AttemptOutcome::Kind::kStopped, nullptr, "", ""};
  return std::nullopt;
}

StoreChannel::StoreChannel(Store& store, Claim claim, Options options)
    : store_(store), claim_(std::move(claim)), options_(std::move(options)) {}

AttemptChannel::Answer StoreChannel::Report(const std::optional<Progress>& progress) {
  Answer answer;
  answer.held = (!progress || store_.WriteProgress(claim_, progress->done, progress->total,
                                                   progress->metrics)) &&
                store_.RenewLease(claim_, options_.lease_s, &answer.cancel);
  return answer;
}

Status StoreChannel::Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) {
  return Checkpoint(step, kind, bytes, Sha256Hex(bytes));
}

Status StoreChannel::Checkpoint(int64_t step, std::string_view kind, const std::string& bytes,
                                const std::string& sha256) {
  const std::string rel = data_paths::CheckpointFile(claim_.job_id, claim_.attempt, step, kind);
  if (Status written = WriteFileAtomic(options_.data_dir / rel, bytes); !written.ok()) {
    return written.WithMessagePrefix("checkpoint at step " + std::to_string(step) + ": ");
  }
  std::error_code ec;
  if (!store_.AddCheckpoint(claim_, step, std::string(kind), rel,
                            static_cast<int64_t>(bytes.size()), sha256)) {
    fs::remove(options_.data_dir / rel, ec);
    return Status(ErrorCode::kLeaseLost, "job " + std::to_string(claim_.job_id) + " changed hands");
  }
  LogCheckpoint(claim_, step, kind);
  // A job keeps a bounded number of periodic checkpoints (and its best and final ones).
  for (const std::string& old :
       PruneCheckpoints(store_, claim_.job_id, options_.keep_checkpoints)) {
    fs::remove(options_.data_dir / old, ec);
  }
  return Status::Ok();
}

bool StoreChannel::Record(const json& episode) {
  return store_.AddRecording(claim_, episode.dump());
}

std::optional<std::string> StoreChannel::Finish(const AttemptOutcome& outcome) {
  bool done = false;
  switch (outcome.kind) {
    case AttemptOutcome::Kind::kSucceeded: {
      // A target's result records the prior checkpoint it ran on. The prior has finished (the
      // target depended on it), so choosing again gives the checkpoint its inputs named.
      json result = outcome.result;
      if (claim_.kind == job_kind::kTarget && result.is_object() && claim_.spec.contains("prior")) {
        if (auto chosen = ReferencedCheckpoint(store_, claim_.spec["prior"])) {
          result["prior_checkpoint"] = CheckpointChoiceJson(*chosen);
        }
      }
      done = FinishJob(store_, claim_, Ending::kSucceeded, result);
      break;
    }
    case AttemptOutcome::Kind::kFailed:
      done = FinishJob(store_, claim_, Ending::kFailed, outcome.result, outcome.reason,
                       outcome.message);
      break;
    case AttemptOutcome::Kind::kStopped: {
      bool cancel = false;
      if (!store_.RenewLease(claim_, options_.lease_s, &cancel)) return std::nullopt;
      if (cancel) {
        done = FinishJob(store_, claim_, Ending::kCancelled, nullptr, "cancelled",
                         "cancelled by request");
      } else if (options_.on_stop == OnStop::kRequeue) {
        done = FinishJob(store_, claim_, Ending::kRequeued);
      } else {
        done = store_.Interrupt(claim_,
                                "the batch step was stopped by a signal (a time limit, a "
                                "preemption, scancel)") != Store::Abandoned::kFenceLost;
        if (done) LogIfRequeued(store_, claim_.job_id);
      }
      break;
    }
  }
  if (!done) return std::nullopt;
  const std::optional<Job> job = store_.Get(claim_.job_id);
  return job ? job->state : std::string();
}

namespace {

// The run's reports, batched: the heartbeat thread reports progress and metrics (renewing the
// lease and learning of a cancellation); checkpoints report them first.
class Batcher {
 public:
  explicit Batcher(AttemptChannel& channel) : channel_(channel) {}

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
  // One flush at a time (the heartbeat's and a checkpoint's), so that the points a checkpoint's
  // flush finds gone are stored before it returns.
  void Flush() {
    std::lock_guard<std::mutex> flushing(flush_mu_);
    std::optional<AttemptChannel::Progress> progress;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (dirty_ || !pending_.empty()) {
        progress = AttemptChannel::Progress{done_, total_, {}};
        progress->metrics.swap(pending_);
        dirty_ = false;
      }
    }
    const AttemptChannel::Answer answer = channel_.Report(progress);
    if (!answer.held) lost_ = true;
    if (answer.cancel) cancel_ = true;
  }
  // One heartbeat; an error (the database busy, the daemon unreachable) waits for the next.
  void Beat() {
    try {
      Flush();
    } catch (const std::exception&) {
    }
  }
  bool lost() const { return lost_; }
  bool cancelled() const { return cancel_; }
  void MarkLost() { lost_ = true; }
  // A checkpoint that could not be stored: the run stops, and fails with the first such error.
  void Fail(Status error) {
    std::lock_guard<std::mutex> lock(mu_);
    if (fault_.ok()) fault_ = std::move(error);
    failed_ = true;
  }
  bool failed() const { return failed_; }
  Status fault() {
    std::lock_guard<std::mutex> lock(mu_);
    return fault_;
  }

 private:
  AttemptChannel& channel_;
  std::mutex flush_mu_;  // held across a whole Flush; taken before mu_
  std::mutex mu_;
  std::vector<MetricRow> pending_;  // GUARDED_BY(mu_)
  int64_t done_ = 0, total_ = 0;    // GUARDED_BY(mu_)
  bool dirty_ = false;              // GUARDED_BY(mu_): progress not yet reported
  Status fault_;                    // GUARDED_BY(mu_)
  std::atomic<bool> lost_{false}, cancel_{false}, failed_{false};
};

learner::RunHooks Hooks(Batcher& batcher, AttemptChannel& channel,
                        const AttemptRunOptions& options) {
  learner::RunHooks hooks;
  hooks.on_metrics = [&batcher](std::span<const learner::MetricPoint> p) { batcher.AddMetrics(p); };
  hooks.on_progress = [&batcher](int64_t done, int64_t total) { batcher.SetProgress(done, total); };
  hooks.on_checkpoint = [&batcher, &channel](int64_t step, std::string_view kind,
                                             const std::string& bytes) {
    batcher.Flush();  // the metrics up to a checkpoint are stored before it
    Status stored = channel.Checkpoint(step, kind, bytes);
    if (stored.code() == ErrorCode::kLeaseLost) {
      batcher.MarkLost();
    } else if (!stored.ok()) {
      batcher.Fail(std::move(stored));
    }
  };
  hooks.should_stop = [&batcher, &options] {
    return (options.stop && options.stop()) || batcher.cancelled() || batcher.lost() ||
           batcher.failed();
  };
  hooks.update_threads = options.update_threads;
  hooks.on_recorded_episode = [&batcher, &channel](const json& episode) {
    if (!channel.Record(episode)) batcher.MarkLost();
  };
  return hooks;
}

}  // namespace

AttemptEnd RunAttempt(JobRunner& runner, const learner::RunRequest& request,
                      AttemptChannel& channel, const AttemptRunOptions& options) {
  Batcher batcher(channel);
  const learner::RunHooks hooks = Hooks(batcher, channel, options);
  AttemptEnd end;
  {
    // Stopped (on the way out of this block) before the last report.
    Heartbeat heartbeat(options.heartbeat, [&] { batcher.Beat(); });
    try {
      end.outcome = OutcomeOf(runner.Run(request, hooks));
    } catch (const std::exception& e) {
      end.outcome = FailedOutcome(InternalError(e.what()));
    }
  }
  if (batcher.failed()) end.outcome = FailedOutcome(batcher.fault());
  if (!batcher.lost()) batcher.Flush();
  if (batcher.lost()) return end;  // another attempt owns the job now; record nothing
  end.state = channel.Finish(end.outcome);
  return end;
}

}  // namespace needlerl::server
