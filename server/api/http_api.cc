#include "server/api/http_api.h"
#include "server/common/data_paths.h"

#include <httplib.h>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "server/api/http_pages.h"
#include "server/api/http_util.h"
#include "server/common/json_text.h"
#include "server/common/log.h"
#include "server/common/timestamp.h"
#include "server/exec/executor.h"
#include "server/http/http_guard.h"
#include "server/http/httplib_adapter.h"
#include "server/http/json_body.h"
#include "server/jobs/job_progress.h"
#include "server/store/job_log.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// A store action on a job that was refused (not_found, conflict) is the answer.
void CheckAction(const Status& done) {
  if (!done.ok()) throw ApiError(done);
}

// The Idempotency-Key of a submission, if it has one (1 to 200 characters; 400 otherwise).
std::optional<std::string> IdempotencyKey(const httplib::Request& req) {
  if (!req.has_header("Idempotency-Key")) return std::nullopt;
  std::string key = req.get_header_value("Idempotency-Key");
  if (key.empty() || key.size() > 200) {
    throw ApiError(ErrorCode::kInvalidHeader, "Idempotency-Key: must be 1 to 200 characters",
                   "Idempotency-Key");
  }
  return key;
}

}  // namespace

Api::Api(Store& store, JobRunner& runner, Executor* workers, ApiOptions options)
    : store_(store),
      runner_(runner),
      workers_(workers),
      options_(std::move(options)),
      work_(store, workers,
            WorkApiOptions{options_.data_dir, options_.work_lease_s, options_.keep_checkpoints}),
      estimator_(runner, [this](const std::string& key) {
        return FinishedRunsLike(store_, runner_, key);
      }) {
  std::vector<RequestMetrics::RouteLabel> labels;
  for (const RouteInfo& route : Routes()) {
    labels.push_back({RouteTemplate(route), route.method});
    route_templates_.push_back(labels.back().route);
  }
  requests_ = std::make_unique<RequestMetrics>(std::move(labels));
}

const std::vector<Route<Api>>& Api::RestRoutes() {
  static const std::vector<Route<Api>> kRoutes = {
      {"POST", "/api/v1/jobs", &Api::SubmitJob},
      {"GET", "/api/v1/jobs", &Api::ListJobs},
      {"GET", R"(/api/v1/jobs/(\d+))", &Api::GetJob},
      {"POST", R"(/api/v1/jobs/(\d+)/cancel)", &Api::CancelJob},
      {"POST", R"(/api/v1/jobs/(\d+)/retry)", &Api::RetryJob},
      {"DELETE", R"(/api/v1/jobs/(\d+))", &Api::DeleteJob},
      {"GET", R"(/api/v1/jobs/(\d+)/metrics)", &Api::JobMetrics},
      {"GET", R"(/api/v1/jobs/(\d+)/curves)", &Api::JobCurves},
      {"GET", R"(/api/v1/jobs/(\d+)/events)", &Api::JobEvents},
      {"GET", R"(/api/v1/jobs/(\d+)/checkpoints)", &Api::JobCheckpoints},
      {"GET", R"(/api/v1/checkpoints/(\d+))", &Api::DownloadCheckpoint},
      {"GET", R"(/api/v1/jobs/(\d+)/report)", &Api::JobReport},
      {"GET", R"(/api/v1/jobs/(\d+)/episodes)", &Api::JobEpisodes},
      {"GET", "/api/v1/info", &Api::Info},
      {"GET", "/api/v1/schemas", &Api::ListSchemas},
      {"GET", "/api/v1/openapi.json", &Api::OpenApi},
      {"GET", R"(/api/v1/schemas/([A-Za-z0-9_.-]+))", &Api::GetSchema},
  };
  return kRoutes;
}

const std::vector<Route<Api>>& Api::DaemonRoutes() {
  constexpr RouteKind kNoRoute = RouteKind::kNoRoute;
  static const std::vector<Route<Api>> kRoutes = {
      {"GET", "/healthz", &Api::Health},
      {"GET", "/metrics", &Api::Prometheus},
      {"GET", "/api/.*", &Api::NoRoute, false, kNoRoute},
      {"GET", "/.*", &Api::Static, false, RouteKind::kStatic},
      // Whatever the routes above do not serve, for every method httplib dispatches.
      {"POST", "/.*", &Api::NoRoute, false, kNoRoute},
      {"PUT", "/.*", &Api::NoRoute, false, kNoRoute},
      {"PATCH", "/.*", &Api::NoRoute, false, kNoRoute},
      {"DELETE", "/.*", &Api::NoRoute, false, kNoRoute},
      {"OPTIONS", "/.*", &Api::NoRoute, false, kNoRoute},
  };
  return kRoutes;
}

const std::vector<RouteInfo>& Api::Routes() {
  static const std::vector<RouteInfo> kRoutes = [] {
    std::vector<RouteInfo> out;
    for (const Route<Api>& route : RestRoutes()) out.push_back(route.info());
    for (const Route<WorkApi>& route : WorkApi::Routes()) out.push_back(route.info());
    for (const Route<Api>& route : DaemonRoutes()) out.push_back(route.info());
    return out;
  }();
  return kRoutes;
}

std::vector<Api::RouteName> Api::DocumentedRoutes() {
  std::vector<RouteName> out;
  for (const RouteInfo& route : Routes()) {
    if (route.kind != RouteKind::kOperation) continue;
    out.push_back({route.method, RouteTemplate(route)});
  }
  return out;
}

std::string Api::AllowedMethods(const std::string& path) {
  static const MethodDispatch dispatch = [] {
    std::vector<MethodPattern> patterns;
    for (const RouteInfo& route : Routes()) {
      patterns.push_back({route.method, route.pattern, route.kind != RouteKind::kNoRoute});
    }
    return MethodDispatch(std::move(patterns));
  }();
  return dispatch.Allowed(path);
}

void Api::Register(httplib::Server& server) {
  // In the order of Routes(): for each method httplib takes the first route that matches.
  const BodyLimits limits{options_.body_limit, options_.upload_limit};
  size_t index = AddRoutes(server, *this, RestRoutes(), 0, limits);
  index = work_.Register(server, index, limits);
  AddRoutes(server, *this, DaemonRoutes(), index, limits);
  GuardServer(server, GuardOptions{options_.token, options_.server_names, options_.allowed_origins,
                                   options_.body_limit, options_.upload_limit});
  // After each response is written, with the status sent: the access line, then the request
  // counters of /metrics (which forget the thread's request).
  server.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
    LogAccess(req, res);
    requests_->Record(req.method, res.status);
  });
}

json Api::JobJson(const Job& job, bool detailed) {
  const double now = NowSeconds();
  std::optional<ChildrenSummary> children;
  if (IsStudyKind(job.kind)) children = store_.queue().Children(job.id);
  JobView view = ViewJob(job, children ? &*children : nullptr, now);
  json out = {{"id", job.id},
              {"kind", job.kind},
              {"name", job.name},
              {"state", view.state},
              {"priority", job.priority},
              {"parent_id", job.parent_id ? json(*job.parent_id) : json()},
              {"attempts", job.attempts},
              {"interrupted", job.interrupted},
              {"max_attempts", job.max_attempts},
              {"cancel_requested", job.cancel_requested},
              {"progress", std::move(view.progress)},
              {"spec", job.spec},
              {"result", job.result},
              {"error", job.error_reason ? json{{"reason", *job.error_reason},
                                                {"message", job.error_message.value_or("")}}
                                         : json()},
              {"created_at", Rfc3339(job.created_at)},
              {"started_at", Rfc3339OrNull(job.started_at)},
              {"finished_at", Rfc3339OrNull(job.finished_at)},
              {"updated_at", Rfc3339(job.updated_at)},
              {"source_checkpoint", SourceCheckpoint(job)},
              {"waiting_for_storage", WaitingForStorage(store_, view.state)}};
  if (detailed) {
    out["depends_on"] = job.depends_on;
    out["children"] = job.children;
    // Where a Slurm executor ran it: every Slurm job of every attempt (result.slurm).
    if (auto runs = store_.queue().SlurmRuns(job.id); !runs.empty()) {
      if (!out["result"].is_object()) out["result"] = json::object();
      out["result"]["slurm"] = SlurmRunsJson(runs);
    }
  }
  return out;
}

json Api::SourceCheckpoint(const Job& job) {
  const auto IdIn = [](const json& ref) -> std::optional<int64_t> {
    if (!ref.is_object() || !ref.contains("checkpoint") || !ref["checkpoint"].is_number_integer())
      return std::nullopt;
    return ref["checkpoint"].get<int64_t>();
  };
  const KindInputs inputs = InputsOf(job.kind);
  std::optional<int64_t> id;
  if (inputs == KindInputs::kCheckpoint) id = IdIn(job.spec);
  if (inputs == KindInputs::kPrior) {
    id = job.result.is_object() ? IdIn(job.result.value("prior_checkpoint", json())) : std::nullopt;
    if (!id) id = IdIn(job.spec.value("prior", json()));
  }
  if (!id) return nullptr;
  auto row = store_.results().GetCheckpoint(*id);
  if (!row) return {{"id", *id}};
  json out = {{"id", row->id}, {"job_id", row->job_id}, {"step", row->step}, {"kind", row->kind}};
  // What an evaluation runs: the network of the job that trained the checkpoint.
  if (inputs == KindInputs::kCheckpoint) {
    const std::optional<Job> source = store_.queue().Get(row->job_id);
    const json config = source ? source->spec.value("config", json::object()) : json::object();
    json network = json::object();
    for (const char* key : {"hidden_layers", "hidden_units", "precision"}) {
      if (config.contains(key)) network[key] = config[key];
    }
    out["network"] = network;
  }
  return out;
}

ValidatedSpec Api::ValidateSubmission(const httplib::Request& req) {
  json spec = ParseJsonBody(req.body);
  SpecContext context;
  context.job_kind = [this](int64_t id) -> std::optional<std::string> {
    auto job = store_.queue().Get(id);
    if (!job) return std::nullopt;
    return job->kind;
  };
  context.checkpoint_job_kind = [this](int64_t id) -> std::optional<std::string> {
    auto row = store_.results().GetCheckpoint(id);
    if (!row) return std::nullopt;
    auto job = store_.queue().Get(row->job_id);
    if (!job) return std::nullopt;
    return job->kind;
  };
  Result<ValidatedSpec> validated = ValidateSpec(spec, runner_, context, options_.limits);
  if (!validated.ok()) {
    // The message names the field too, for a reader of the message alone.
    const Status& error = validated.status();
    throw ApiError(error.code(), error.ToString(), error.field());
  }
  return std::move(validated).value();
}

void Api::CheckStorage(httplib::Response& res) {
  store_.health().Probe();
  const std::optional<StorageHealth::Degraded> degraded = store_.health().degraded();
  if (!degraded) return;
  res.set_header("Retry-After", "30");
  throw ApiError(degraded->fault.code(),
                 "the data directory cannot take writes (" + degraded->fault.message() +
                     "); nothing was submitted. Jobs wait until it can; GET /healthz says when");
}

namespace {

// Whether the submission asks for a dry run (?dry_run=true; false or absent: a submission).
bool DryRunRequested(const httplib::Request& req) {
  if (!req.has_param("dry_run")) return false;
  const std::string value = req.get_param_value("dry_run");
  if (value == "true" || value == "1") return true;
  if (value == "false" || value == "0") return false;
  throw ApiError(ErrorCode::kInvalidParameter,
                 "dry_run: must be true or false, got \"" + BriefText(value) + "\"", "dry_run");
}

}  // namespace

void Api::DryRun(const httplib::Request& req, httplib::Response& res, const ValidatedSpec& v) {
  Parallelism parallel;
  parallel.slots = workers_ ? workers_->size() : 1;
  if (workers_ && workers_->name() == "slurm") parallel.unit = "Slurm job(s)";
  if (std::optional<int64_t> slots = QueryInt(req, "parallel", 1, 100000)) {
    parallel.slots = static_cast<int>(*slots);
  }
  // An evaluation costs what its checkpoint's trainer costs per step.
  const auto trained_spec = [this](int64_t checkpoint_id) -> std::optional<json> {
    const auto row = store_.results().GetCheckpoint(checkpoint_id);
    const auto job = row ? store_.queue().Get(row->job_id) : std::nullopt;
    if (!job) return std::nullopt;
    return LearningPart(job->spec);
  };
  Result<json> answer = estimator_.Estimate(v, parallel, trained_spec);
  if (!answer.ok()) throw ApiError(answer.status());
  SendJson(res, 200, *answer);
}

void Api::SubmitJob(const httplib::Request& req, httplib::Response& res) {
  ValidatedSpec v = ValidateSubmission(req);
  // A dry run stores nothing: it needs neither room in the queue nor a writable disk.
  if (DryRunRequested(req)) return DryRun(req, res, v);
  CheckStorage(res);
  if (std::optional<std::string> key = IdempotencyKey(req)) v.root.idempotency_key = *key;
  // A cap on what waits to run, checked in the insert's transaction (concurrent submissions
  // cannot pass it together); a resubmission with a known Idempotency-Key adds nothing.
  const Result<JobQueue::Submitted> inserted =
      store_.queue().Submit(v.root, v.children, options_.max_queued);
  if (inserted.status().code() == ErrorCode::kQueueFull) res.set_header("Retry-After", "60");
  if (!inserted.ok()) throw ApiError(inserted.status());
  const JobQueue::Submitted submitted = *inserted;
  Job job = *store_.queue().Get(submitted.id);
  if (!submitted.created && job.spec != v.root.spec) {
    throw ApiError(ErrorCode::kIdempotencyConflict,
                   "Idempotency-Key was used before for job " + std::to_string(job.id) +
                       " with a different spec",
                   "Idempotency-Key");
  }
  if (submitted.created) {
    LogSubmitted(store_, job);
    ++jobs_submitted_;
    if (workers_) workers_->Wake();
  }
  res.set_header("Location", "/api/v1/jobs/" + std::to_string(job.id));
  SendJson(res, submitted.created ? 201 : 200, JobJson(job, true));
}

void Api::ListJobs(const httplib::Request& req, httplib::Response& res) {
  JobFilter filter;
  if (req.has_param("state")) {
    filter.state = req.get_param_value("state");
    if (!OneOf(job_state::kAll, *filter.state)) {
      throw ApiError(ErrorCode::kInvalidParameter,
                     "state: must be one of " + Listed(job_state::kAll) + ", got \"" +
                         BriefText(*filter.state) + "\"",
                     "state");
    }
  }
  if (req.has_param("kind")) {
    filter.kind = req.get_param_value("kind");
    if (!OneOf(kJobKindNames, *filter.kind)) {
      throw ApiError(ErrorCode::kInvalidParameter,
                     "kind: must be one of " + Listed(kJobKindNames) + ", got \"" +
                         BriefText(*filter.kind) + "\"",
                     "kind");
    }
  }
  filter.parent_id = QueryInt(req, "parent", 1, INT64_MAX);
  // Newest first: the cursor (or the older `after`, an id) pages to older jobs. One more than
  // the page is read, to know whether a next page exists.
  const PageRequest page = ReadPage(req, 50, 500);
  filter.after = page.after ? page.after : QueryInt(req, "after", 1, INT64_MAX);
  filter.limit = page.limit + 1;
  std::vector<Job> list = store_.queue().List(filter);
  std::optional<int64_t> last;
  if (list.size() > static_cast<size_t>(page.limit)) {
    list.pop_back();
    last = list.back().id;
  }
  json jobs = json::array();
  for (const Job& job : list) jobs.push_back(JobJson(job, false));
  json next_cursor = NextPage(req, res, last);
  SendJson(
      res, 200,
      {{"jobs", jobs}, {"next_after", last ? json(*last) : json()}, {"next_cursor", next_cursor}});
}

void Api::GetJob(const httplib::Request& req, httplib::Response& res) {
  SendJson(res, 200, JobJson(MustGetJob(store_, req), true));
}

void Api::CancelJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  CheckAction(store_.queue().Cancel(id));
  if (workers_) workers_->Wake();  // a remote executor cancels the job's batch job
  const Job job = *store_.queue().Get(id);
  // A job that was not running is cancelled at once; a running one when its worker stops.
  log::Info("job cancel requested", {{"id", id}, {"state", job.state}});
  SendJson(res, 200, JobJson(job, true));
}

void Api::RetryJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  CheckAction(store_.queue().Retry(id));
  log::Info("job retried", {{"id", id}});
  if (workers_) workers_->Wake();
  SendJson(res, 200, JobJson(*store_.queue().Get(id), true));
}

void Api::DeleteJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  std::vector<std::string> files;
  CheckAction(store_.Delete(id, &files));
  // The rows are gone; the files follow (a crash here leaves only unreferenced files).
  std::error_code ec;
  for (const std::string& f : files) std::filesystem::remove(options_.data_dir / f, ec);
  std::filesystem::remove_all(data_paths::JobCheckpointsDir(options_.data_dir, id), ec);
  res.status = 204;
}

void Api::NoRoute(const httplib::Request& req, httplib::Response& res) {
  const std::string allow = AllowedMethods(req.path);
  if (allow.empty()) {
    throw ApiError(ErrorCode::kNotFound, "no route for " + req.method + " " + BriefText(req.path));
  }
  res.set_header("Allow", allow);
  throw ApiError(ErrorCode::kMethodNotAllowed,
                 req.method + " is not a method of " + BriefText(req.path) + "; it has " + allow);
}

}  // namespace needlerl::server
