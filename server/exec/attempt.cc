// One attempt of a job over any transport (attempt.h).
#include "server/exec/attempt.h"

#include <chrono>
#include <mutex>
#include <thread>
#include <utility>

#include "server/common/data_paths.h"
#include "server/common/files.h"
#include "server/common/heartbeat.h"
#include "server/common/json_text.h"
#include "server/jobs/job_service.h"
#include "server/jobs/spec.h"
#include "server/store/db.h"
#include "server/store/job_log.h"
#include "server/store/job_vocab.h"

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
  const std::optional<CheckpointChoice> chosen = ReferencedCheckpoint(store.results(), ref);
  if (!chosen) {
    return IoError(by_job ? what + ": job " + ref["job"].dump() + " has no checkpoint"
                          : what + ": checkpoint " + ref["checkpoint"].dump() + " is gone");
  }
  store.queue().AddEvent(for_job, "info", what + ": " + CheckpointChoiceLabel(*chosen));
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

// The string at `key` of /finish's body, `fallback` when absent; an invalid_body error naming
// the key when it is not a string.
Result<std::string> OptionalString(const json& body, const char* key, std::string fallback) {
  if (!body.contains(key)) return fallback;
  if (!body[key].is_string()) {
    return Status(ErrorCode::kInvalidBody,
                  std::string(key) + ": must be a string, got " + Brief(body[key]), key);
  }
  return body[key].get<std::string>();
}

}  // namespace

ErrorCode RunFailureCode(ErrorCode code) {
  for (ErrorCode known : {ErrorCode::kInvalidSpec, ErrorCode::kDiverged, ErrorCode::kIoError,
                          ErrorCode::kCheckpointCorrupt}) {
    if (code == known) return code;
  }
  return ErrorCode::kInternal;
}

Result<AttemptInputs> ResolveInputs(Store& store, const Claim& claim) {
  const JobKind* kind = FindJobKind(claim.kind);
  if (!kind)
    return InternalError("job " + std::to_string(claim.job_id) + ": no kind " + claim.kind);
  if (!kind->runs()) {
    return InternalError("a " + claim.kind + " job is summarised by the queue, not run");
  }
  AttemptInputs in;
  in.spec = LearningPart(claim.spec);
  in.resume = store.results().LatestCheckpoint(claim.job_id, false);
  if (kind->inputs == KindInputs::kPrior) {
    Result<CheckpointRow> prior = Referenced(store, claim.spec["prior"], "prior", claim.job_id);
    if (!prior.ok()) return prior.status();
    in.prior = *prior;
  }
  if (kind->inputs == KindInputs::kCheckpoint) {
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
  if (const std::string digest = Sha256Hex(*bytes); digest != row.sha256) {
    return Status(ErrorCode::kCheckpointCorrupt, what + " is corrupt: its bytes hash to sha256 " +
                                                     digest + ", the store " + "recorded " +
                                                     row.sha256 + "; it is not used");
  }
  return bytes;
}

AttemptOutcome OutcomeOf(const learner::RunResult& result) {
  switch (result.outcome) {
    case learner::RunOutcome::kSucceeded:
      return {AttemptOutcome::Kind::kSucceeded, result.result, Status::Ok()};
    case learner::RunOutcome::kFailed:
      return {AttemptOutcome::Kind::kFailed, result.result,
              Status(RunFailureCode(result.error.code()), result.error.ToString())};
    case learner::RunOutcome::kStopped:
      break;
  }
  return {AttemptOutcome::Kind::kStopped, nullptr, Status::Ok()};
}

AttemptOutcome FailedOutcome(Status error) {
  return {AttemptOutcome::Kind::kFailed, nullptr, std::move(error)};
}

json OutcomeJson(const AttemptOutcome& outcome) {
  switch (outcome.kind) {
    case AttemptOutcome::Kind::kSucceeded:
      return {{"outcome", "succeeded"}, {"result", outcome.result}};
    case AttemptOutcome::Kind::kFailed:
      return {{"outcome", "failed"},
              {"result", outcome.result},
              {"reason", outcome.error.code_name()},
              {"message", outcome.error.message()}};
    case AttemptOutcome::Kind::kStopped:
      break;
  }
  return {{"outcome", "stopped"}};
}

Result<AttemptOutcome> OutcomeFromJson(const json& body) {
  const json outcome = body.value("outcome", json(""));
  const json result = body.value("result", json());
  if (outcome == "succeeded") return AttemptOutcome{AttemptOutcome::Kind::kSucceeded, result, {}};
  if (outcome == "stopped") return AttemptOutcome{AttemptOutcome::Kind::kStopped, nullptr, {}};
  if (outcome != "failed") {
    const std::string got =
        outcome.is_string() ? BriefText(outcome.get<std::string>()) : Brief(outcome);
    return Status(ErrorCode::kInvalidBody,
                  "outcome: must be \"succeeded\", \"failed\" or \"stopped\", got \"" + got + "\"",
                  "outcome");
  }
  Result<std::string> reason = OptionalString(body, "reason", "internal");
  if (!reason.ok()) return reason.status();
  Result<std::string> message = OptionalString(body, "message", "the batch step failed");
  if (!message.ok()) return message.status();
  const ErrorCode code = CodeFromName(*reason).value_or(ErrorCode::kInternal);
  return AttemptOutcome{AttemptOutcome::Kind::kFailed, result,
                        Status(RunFailureCode(code), std::move(*message))};
}

StoreChannel::StoreChannel(Store& store, Claim claim, Options options)
    : store_(store), claim_(std::move(claim)), options_(std::move(options)) {}

StoreChannel::~StoreChannel() {
  std::lock_guard<std::mutex> lock(wait_mu_);
  if (waiting_) store_.health().EndWait(claim_.job_id);
}

bool AttemptChannel::WaitForStorage(const Status&, const std::function<bool()>& stop) {
  // Checked every 100 ms, so that a stop is not kept waiting.
  for (int i = 0; i < 10; ++i) {
    if (stop && stop()) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return !(stop && stop());
}

void StoreChannel::BeginWait() {
  std::lock_guard<std::mutex> lock(wait_mu_);
  if (waiting_) return;
  waiting_ = true;
  store_.health().BeginWait(claim_.job_id);
}

template <typename Write>
auto StoreChannel::Guarded(Write write, bool renews) -> decltype(write()) {
  try {
    auto result = write();
    if (renews) {
      std::lock_guard<std::mutex> lock(wait_mu_);
      if (waiting_) store_.health().EndWait(claim_.job_id);
      waiting_ = false;
    }
    return result;
  } catch (const DbError& e) {
    if (!e.storage_fault().ok()) BeginWait();
    throw;
  }
}

bool StoreChannel::WaitForStorage(const Status& fault, const std::function<bool()>& stop) {
  BeginWait();
  store_.health().Fault(fault);  // a file's error (the database's reach the health themselves)
  return store_.health().WaitWritable(stop);
}

AttemptChannel::Answer StoreChannel::Report(const std::optional<Progress>& progress) {
  Answer answer;
  answer.held = Guarded(
      [&] {
        return (!progress || store_.results().WriteProgress(claim_, progress->done, progress->total,
                                                            progress->metrics)) &&
               store_.queue().RenewLease(claim_, options_.lease_s, &answer.cancel);
      },
      /*renews=*/true);
  return answer;
}

Status StoreChannel::Checkpoint(int64_t step, std::string_view kind, const std::string& bytes) {
  return Checkpoint(step, kind, bytes, Sha256Hex(bytes));
}

Status StoreChannel::Checkpoint(int64_t step, std::string_view kind, const std::string& bytes,
                                const std::string& sha256) {
  const std::string rel = data_paths::CheckpointFile(claim_.job_id, claim_.attempt, step, kind);
  const std::string what = "checkpoint at step " + std::to_string(step) + ": ";
  if (Status written = WriteFileAtomic(options_.data_dir / rel, bytes); !written.ok()) {
    return written.WithMessagePrefix(what);
  }
  std::error_code ec;
  try {
    if (!Guarded(
            [&] {
              return store_.results().AddCheckpoint(claim_, step, std::string(kind), rel,
                                                    static_cast<int64_t>(bytes.size()), sha256);
            },
            false)) {
      fs::remove(options_.data_dir / rel, ec);
      return Status(ErrorCode::kLeaseLost,
                    "job " + std::to_string(claim_.job_id) + " changed hands");
    }
  } catch (const DbError& e) {
    // The file is written again with the row, once the store takes writes.
    fs::remove(options_.data_dir / rel, ec);
    if (e.storage_fault().ok()) throw;
    return e.storage_fault().WithMessagePrefix(what);
  }
  LogCheckpoint(claim_, step, kind);
  // A job keeps a bounded number of periodic checkpoints (and its best and final ones); what a
  // full disk keeps from pruning now goes at the next checkpoint.
  try {
    for (const std::string& old :
         PruneCheckpoints(store_.results(), claim_.job_id, options_.keep_checkpoints)) {
      fs::remove(options_.data_dir / old, ec);
    }
  } catch (const DbError& e) {
    if (e.storage_fault().ok()) throw;
  }
  return Status::Ok();
}

bool StoreChannel::Record(const json& episode) {
  return Guarded([&] { return store_.results().AddRecording(claim_, episode.dump()); }, false);
}

std::optional<std::string> StoreChannel::Finish(const AttemptOutcome& outcome) {
  return Guarded([&] { return FinishOnce(outcome); }, /*renews=*/true);
}

std::optional<std::string> StoreChannel::FinishOnce(const AttemptOutcome& outcome) {
  bool done = false;
  switch (outcome.kind) {
    case AttemptOutcome::Kind::kSucceeded: {
      // A run from a prior records the prior checkpoint it ran on. The prior has finished (the
      // run depended on it), so choosing again gives the checkpoint its inputs named.
      json result = outcome.result;
      if (InputsOf(claim_.kind) == KindInputs::kPrior && result.is_object() &&
          claim_.spec.contains("prior")) {
        if (auto chosen = ReferencedCheckpoint(store_.results(), claim_.spec["prior"])) {
          result["prior_checkpoint"] = CheckpointChoiceJson(*chosen);
        }
      }
      done = FinishJob(store_, claim_, Ending::kSucceeded, result);
      break;
    }
    case AttemptOutcome::Kind::kFailed:
      done = FinishJob(store_, claim_, Ending::kFailed, outcome.result,
                       std::string(outcome.error.code_name()), outcome.error.message());
      break;
    case AttemptOutcome::Kind::kStopped: {
      bool cancel = false;
      if (!store_.queue().RenewLease(claim_, options_.lease_s, &cancel)) return std::nullopt;
      if (cancel) {
        done = FinishJob(store_, claim_, Ending::kCancelled, nullptr, "cancelled",
                         "cancelled by request");
      } else if (options_.on_stop == OnStop::kRequeue) {
        done = FinishJob(store_, claim_, Ending::kRequeued);
      } else {
        done = store_.queue().Interrupt(claim_,
                                        "the batch step was stopped by a signal (a time limit, a "
                                        "preemption, scancel)") != JobQueue::Abandoned::kFenceLost;
        if (done) LogIfRequeued(store_, claim_.job_id);
      }
      break;
    }
  }
  if (!done) return std::nullopt;
  const std::optional<Job> job = store_.queue().Get(claim_.job_id);
  return job ? job->state : std::string();
}

}  // namespace needlerl::server
