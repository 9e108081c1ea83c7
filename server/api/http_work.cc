// The worker protocol's routes (http_work.h).
#include "server/api/http_work.h"

#include <fcntl.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "server/api/http_util.h"
#include "server/common/data_paths.h"
#include "server/common/files.h"
#include "server/common/json_text.h"
#include "server/common/log.h"
#include "server/exec/attempt.h"
#include "server/exec/executor.h"
#include "server/http/json_body.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr const char* kBatchOwnerPrefix = "slurm:";
constexpr size_t kMaxMetricsPerRequest = 100000;

// A JSON body that must be an object.
json ObjectBody(const httplib::Request& req) {
  json body = req.body.empty() ? json::object() : ParseJsonBody(req.body);
  if (!body.is_object()) throw ApiError(ErrorCode::kInvalidBody, "the body must be a JSON object");
  return body;
}

// The count at `key` of a progress body (0 when absent); 400 naming it when it is not a
// non-negative integer.
int64_t StepCount(const json& body, const char* key) {
  if (!body.contains(key)) return 0;
  const json& value = body[key];
  if (!value.is_number_integer() || value.get<int64_t>() < 0) {
    throw ApiError(ErrorCode::kInvalidBody,
                   std::string(key) + ": must be a non-negative integer, got " + Brief(value), key);
  }
  return value.get<int64_t>();
}

}  // namespace

WorkApi::WorkApi(Store& store, Executor* workers, WorkApiOptions options)
    : store_(store), workers_(workers), options_(std::move(options)) {}

const std::vector<Route<WorkApi>>& WorkApi::Routes() {
  static const std::vector<Route<WorkApi>> kRoutes = {
      {"POST", R"(/api/v1/work/(\d+)/start)", &WorkApi::Start},
      {"POST", R"(/api/v1/work/(\d+)/progress)", &WorkApi::Progress},
      {"POST", R"(/api/v1/work/(\d+)/checkpoints)", &WorkApi::Checkpoint, true},
      {"POST", R"(/api/v1/work/(\d+)/episode-log)", &WorkApi::PutEpisodeLog, true},
      {"GET", R"(/api/v1/work/(\d+)/episode-log)", &WorkApi::GetEpisodeLog},
      {"POST", R"(/api/v1/work/(\d+)/recordings)", &WorkApi::Recording, true},
      {"POST", R"(/api/v1/work/(\d+)/finish)", &WorkApi::Finish},
  };
  return kRoutes;
}

size_t WorkApi::Register(httplib::Server& server, size_t index, const BodyLimits& limits) {
  return AddRoutes(server, *this, Routes(), index, limits);
}

Claim WorkApi::HeldClaim(const httplib::Request& req, bool* cancel_requested) {
  Claim claim;
  claim.job_id = PathId(req);
  claim.owner = req.get_header_value("X-Needlerl-Owner");
  std::string attempt = req.get_header_value("X-Needlerl-Attempt");
  if (claim.owner.rfind(kBatchOwnerPrefix, 0) != 0) {
    throw ApiError(ErrorCode::kInvalidHeader,
                   "X-Needlerl-Owner: must be the lease owner /start returned, got \"" +
                       BriefText(claim.owner) + "\"",
                   "X-Needlerl-Owner");
  }
  if (attempt.empty() || attempt.size() > 9 ||
      attempt.find_first_not_of("0123456789") != std::string::npos) {
    throw ApiError(ErrorCode::kInvalidHeader,
                   "X-Needlerl-Attempt: must be the attempt /start returned, got \"" +
                       BriefText(attempt) + "\"",
                   "X-Needlerl-Attempt");
  }
  claim.attempt = std::stoi(attempt);
  bool cancel = false;
  if (!store_.queue().RenewLease(claim, options_.lease_s, &cancel)) {
    throw ApiError(ErrorCode::kLeaseLost, "job " + std::to_string(claim.job_id) + " attempt " +
                                              attempt + " is no longer held by " + claim.owner +
                                              " (requeued, cancelled or claimed again)");
  }
  if (cancel_requested) *cancel_requested = cancel;
  return claim;
}

StoreChannel WorkApi::Channel(const Claim& claim) const {
  return StoreChannel(store_, claim,
                      {options_.data_dir, options_.lease_s, options_.keep_checkpoints,
                       StoreChannel::OnStop::kInterrupt});
}

void WorkApi::Start(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  json body = ObjectBody(req);
  const std::string id = std::to_string(job.id);
  if (job.state != job_state::kRunning || !job.lease_owner ||
      job.lease_owner->rfind(kBatchOwnerPrefix, 0) != 0 || IsStudyKind(job.kind)) {
    throw ApiError(ErrorCode::kNotClaimed, "job " + id + " is " + job.state + " (" + job.kind +
                                               "), not running on a batch executor");
  }
  if (body.contains("attempt") && !body["attempt"].is_null() &&
      (!body["attempt"].is_number_integer() || body["attempt"].get<int>() != job.attempts)) {
    throw ApiError(ErrorCode::kStaleAttempt,
                   "job " + id + " is on attempt " + std::to_string(job.attempts) + ", not " +
                       Brief(body["attempt"]),
                   "attempt");
  }
  Claim claim{job.id, *job.lease_owner, job.attempts, job.kind, job.spec};
  bool cancel = false;
  if (!store_.queue().RenewLease(claim, options_.lease_s, &cancel)) {
    throw ApiError(ErrorCode::kLeaseLost, "job " + id + " changed hands while starting");
  }
  Result<AttemptInputs> inputs = ResolveInputs(store_, claim);
  if (!inputs.ok()) {
    // The job fails as a local worker's would: its inputs are gone, no attempt can run.
    Channel(claim).Finish(FailedOutcome(inputs.status()));
    if (workers_) workers_->Wake();
    throw ApiError(ErrorCode::kInputsMissing, "job " + id + ": " + inputs.status().message());
  }
  json out = InputsJson(*inputs);
  out.update({{"job_id", job.id},
              {"owner", claim.owner},
              {"attempt", claim.attempt},
              {"kind", job.kind},
              {"lease_s", options_.lease_s},
              {"cancel_requested", cancel}});
  std::error_code ec;
  auto log_bytes = fs::file_size(data_paths::EpisodeLog(options_.data_dir, job.id), ec);
  out["episode_log_bytes"] = ec ? 0 : log_bytes;
  log::Info("batch step started", {{"id", job.id}, {"attempt", claim.attempt}});
  SendJson(res, 200, out);
}

void WorkApi::Progress(const httplib::Request& req, httplib::Response& res) {
  bool cancel = false;
  Claim claim = HeldClaim(req, &cancel);
  json body = ObjectBody(req);
  std::vector<MetricRow> metrics;
  const json& points = body.value("metrics", json::array());
  if (!points.is_array() || points.size() > kMaxMetricsPerRequest) {
    throw ApiError(ErrorCode::kInvalidBody,
                   "metrics: must be an array of at most " + std::to_string(kMaxMetricsPerRequest) +
                       " [name, step, value] triples",
                   "metrics");
  }
  for (const json& p : points) {
    if (!p.is_array() || p.size() != 3 || !p[0].is_string() || !p[1].is_number_integer() ||
        !p[2].is_number()) {
      throw ApiError(ErrorCode::kInvalidBody, "metrics: each point must be [name, step, value]",
                     "metrics");
    }
    metrics.push_back({p[0].get<std::string>(), p[1].get<int64_t>(), p[2].get<double>()});
  }
  const int64_t done = StepCount(body, "steps_done"), total = StepCount(body, "steps_total");
  // A body without steps is a heartbeat: the lease renewed, the job's progress left as it is.
  std::optional<AttemptChannel::Progress> progress;
  if (body.contains("steps_done") || body.contains("steps_total") || !metrics.empty()) {
    progress = AttemptChannel::Progress{done, total, std::move(metrics)};
  }
  const AttemptChannel::Answer answer = Channel(claim).Report(progress);
  if (!answer.held) {
    throw ApiError(ErrorCode::kLeaseLost, "job " + std::to_string(claim.job_id) + " changed hands");
  }
  SendJson(res, 200, {{"cancel_requested", cancel || answer.cancel}});
}

void WorkApi::Checkpoint(const httplib::Request& req, httplib::Response& res) {
  Claim claim = HeldClaim(req);
  int64_t step = QueryInt(req, "step", 0, INT64_MAX).value_or(-1);
  std::string kind = req.get_param_value("kind");
  if (step < 0) throw ApiError(ErrorCode::kInvalidParameter, "step: is required", "step");
  if (kind != "latest" && kind != "final") {
    throw ApiError(ErrorCode::kInvalidParameter,
                   "kind: must be \"latest\" or \"final\", got \"" + BriefText(kind) + "\"",
                   "kind");
  }
  // The digest is checked on receipt: a checkpoint damaged on the way is refused, not stored.
  const std::string claimed = req.get_header_value("X-Checkpoint-Sha256");
  const std::string actual = Sha256Hex(req.body);
  if (claimed != actual) {
    throw ApiError(ErrorCode::kChecksumMismatch,
                   "X-Checkpoint-Sha256: the body's sha256 is " + actual + ", the header says \"" +
                       BriefText(claimed, 80) + "\"",
                   "X-Checkpoint-Sha256");
  }
  if (Status stored = Channel(claim).Checkpoint(step, kind, req.body, actual); !stored.ok()) {
    throw ApiError(stored);  // lease_lost (409) or io_error (500)
  }
  SendJson(res, 201,
           {{"step", step}, {"kind", kind}, {"bytes", req.body.size()}, {"sha256", actual}});
}

void WorkApi::PutEpisodeLog(const httplib::Request& req, httplib::Response& res) {
  Claim claim = HeldClaim(req);
  auto offset = QueryInt(req, "offset", 0, INT64_MAX);
  if (!offset) throw ApiError(ErrorCode::kInvalidParameter, "offset: is required", "offset");
  fs::path path = data_paths::EpisodeLog(options_.data_dir, claim.job_id);
  std::lock_guard<std::mutex> lock(episode_log_mu_);
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  auto size = fs::file_size(path, ec);
  if (ec) size = 0;
  // The bytes go at `offset`, replacing whatever followed it (a resumed run cuts the log at its
  // checkpoint); a gap would corrupt it.
  if (static_cast<uint64_t>(*offset) > size) {
    throw ApiError(ErrorCode::kOffsetGap,
                   "offset: the daemon holds " + std::to_string(size) + " bytes of the log, got " +
                       std::to_string(*offset),
                   "offset");
  }
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  bool ok = fd >= 0 && ::ftruncate(fd, *offset) == 0;
  size_t written = 0;
  while (ok && written < req.body.size()) {
    ssize_t n = ::pwrite(fd, req.body.data() + written, req.body.size() - written,
                         *offset + static_cast<off_t>(written));
    ok = n > 0;
    if (ok) written += static_cast<size_t>(n);
  }
  ok = ok && ::fsync(fd) == 0;
  if (fd >= 0) ::close(fd);
  if (!ok)
    throw ApiError(ErrorCode::kIoError,
                   "episode log of job " + std::to_string(claim.job_id) + " cannot be written");
  SendJson(res, 200, {{"bytes", *offset + static_cast<int64_t>(req.body.size())}});
}

void WorkApi::GetEpisodeLog(const httplib::Request& req, httplib::Response& res) {
  Claim claim = HeldClaim(req);
  fs::path path = data_paths::EpisodeLog(options_.data_dir, claim.job_id);
  std::error_code ec;
  auto size = fs::file_size(path, ec);
  if (ec) size = 0;
  res.status = 200;
  res.set_content_provider(size, "application/octet-stream",
                           [path](size_t offset, size_t length, httplib::DataSink& sink) {
                             std::ifstream in(path, std::ios::binary);
                             in.seekg(static_cast<std::streamoff>(offset));
                             std::string chunk(std::min<size_t>(length, 1 << 20), '\0');
                             in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
                             if (in.gcount() <= 0) return false;
                             sink.write(chunk.data(), static_cast<size_t>(in.gcount()));
                             return true;
                           });
}

void WorkApi::Recording(const httplib::Request& req, httplib::Response& res) {
  Claim claim = HeldClaim(req);
  json episode = ObjectBody(req);
  if (!Channel(claim).Record(episode)) {
    throw ApiError(ErrorCode::kLeaseLost, "job " + std::to_string(claim.job_id) + " changed hands");
  }
  SendJson(res, 201, {{"ok", true}});
}

void WorkApi::Finish(const httplib::Request& req, httplib::Response& res) {
  Claim claim = HeldClaim(req);
  json body = ObjectBody(req);
  const Result<AttemptOutcome> outcome = OutcomeFromJson(body);
  if (!outcome.ok()) throw ApiError(outcome.status());
  // A stopped step without a cancellation was signalled (a time limit, a preemption): back to
  // the queue, resuming from the checkpoint it has just uploaded, the attempt counted as
  // interrupted; the next submission is the next attempt, so that every Slurm submission of a
  // job carries its own tag and fence.
  // The outcome's record needs what the job is (a target's prior is stamped on its result).
  if (std::optional<Job> job = store_.queue().Get(claim.job_id)) {
    claim.kind = job->kind;
    claim.spec = job->spec;
  }
  const std::optional<std::string> state = Channel(claim).Finish(*outcome);
  if (!state) {
    throw ApiError(ErrorCode::kLeaseLost, "job " + std::to_string(claim.job_id) + " changed hands");
  }
  if (workers_) workers_->Wake();
  SendJson(res, 200, {{"state", *state}});
}

}  // namespace needlerl::server
