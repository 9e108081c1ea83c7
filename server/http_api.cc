#include "server/http_api.h"

#include <httplib.h>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <regex>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "server/executor.h"
#include "server/http_guard.h"
#include "server/http_pages.h"
#include "server/http_server.h"
#include "server/http_util.h"
#include "server/job_log.h"
#include "server/job_progress.h"
#include "server/json_body.h"
#include "server/log.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

constexpr size_t kMaxMessageBytes = 400;

// The request as routing sees it, after CheckRequest: a POST without Content-Length has an empty
// body (what `curl -X POST` sends). (httplib's Request is its own non-const object.)
void Normalize(const httplib::Request& req) {
  if (!req.has_header("Content-Length") && req.method != "GET" && req.method != "HEAD") {
    const_cast<httplib::Request&>(req).headers.emplace("Content-Length", "0");
  }
}

}  // namespace

void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field) {
  json body = {{"error", {{"code", code}, {"message", BriefText(message, kMaxMessageBytes)}}}};
  if (!field.empty()) body["error"]["field"] = BriefText(field, 100);
  res.status = status;
  res.set_content(SafeDump(body), "application/json");
}

namespace {

// The pre-routing check (http_guard.h) and its answer; true when it answered the request.
bool PreRoute(const GuardOptions& guard, const httplib::Request& req, httplib::Response& res) {
  RequestMetrics::Begin();
  // Routes serve ranges themselves (http_server.h); on a server other than GuardedServer, whose
  // Range httplib parses, a Range would still cut our error bodies.
  const_cast<httplib::Request&>(req).ranges.clear();
  std::optional<Refusal> refusal = CheckRequest(req, guard);
  const std::string origin = req.get_header_value("Origin");
  if (!refusal && !origin.empty() && OriginListed(origin, guard)) {
    // An --allow-origin page reads the answers and may send JSON (after a preflight).
    res.set_header("Access-Control-Allow-Origin", origin);
    res.set_header("Vary", "Origin");
    // A preflight is answered here; any other OPTIONS is routed (and refused, 405).
    if (req.method == "OPTIONS" && req.has_header("Access-Control-Request-Method")) {
      res.set_header("Access-Control-Allow-Methods", "GET, POST, DELETE");
      res.set_header("Access-Control-Allow-Headers",
                     "Authorization, Content-Type, Idempotency-Key, Last-Event-ID");
      res.set_header("Access-Control-Max-Age", "600");
      res.status = 204;
      return true;
    }
  }
  if (!refusal) {
    Normalize(req);
    return false;
  }
  if (refusal->status == 401) res.set_header("WWW-Authenticate", "Bearer");
  // The body was not read: the connection cannot carry another request.
  const std::string length = req.get_header_value("Content-Length");
  const bool unread =
      req.has_header("Transfer-Encoding") || length.find_first_not_of('0') != std::string::npos;
  if (refusal->close || unread) {
    res.set_header("Connection", "close");
    GuardedServer::CloseAfterResponse(unread);
  }
  SetError(res, refusal->status, refusal->code, refusal->message);
  return true;
}

// The last resort: an exception no handler caught is a 500 in the error shape, its text only in
// the daemon's log.
void LastResort(const httplib::Request& req, httplib::Response& res, std::exception_ptr error) {
  std::string what = "unknown exception";
  try {
    if (error) std::rethrow_exception(error);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  log::Error(
      "internal error",
      {{"method", req.method}, {"path", BriefText(req.path)}, {"error", BriefText(what, 200)}});
  SetError(res, 500, "internal", "internal error; the daemon's log has the details");
}

}  // namespace

Api::Api(Store& store, JobRunner& runner, Executor* workers, ApiOptions options)
    : store_(store), runner_(runner), workers_(workers), options_(std::move(options)) {
  std::vector<RequestMetrics::RouteLabel> labels;
  for (const Route& route : Routes()) {
    labels.push_back({RouteTemplate(route), route.method});
    route_templates_.push_back(labels.back().route);
  }
  requests_ = std::make_unique<RequestMetrics>(std::move(labels));
}

const std::vector<Api::Route>& Api::Routes() {
  static const std::vector<Route> kRoutes = {
      {"POST", "/api/v1/jobs", &Api::SubmitJob},
      {"GET", "/api/v1/jobs", &Api::ListJobs},
      {"GET", R"(/api/v1/jobs/(\d+))", &Api::GetJob},
      {"POST", R"(/api/v1/jobs/(\d+)/cancel)", &Api::CancelJob},
      {"POST", R"(/api/v1/jobs/(\d+)/retry)", &Api::RetryJob},
      {"DELETE", R"(/api/v1/jobs/(\d+))", &Api::DeleteJob},
      {"GET", R"(/api/v1/jobs/(\d+)/metrics)", &Api::JobMetrics},
      {"GET", R"(/api/v1/jobs/(\d+)/events)", &Api::JobEvents},
      {"GET", R"(/api/v1/jobs/(\d+)/checkpoints)", &Api::JobCheckpoints},
      {"GET", R"(/api/v1/checkpoints/(\d+))", &Api::DownloadCheckpoint},
      {"GET", R"(/api/v1/jobs/(\d+)/report)", &Api::JobReport},
      {"GET", R"(/api/v1/jobs/(\d+)/episodes)", &Api::JobEpisodes},
      {"GET", "/api/v1/info", &Api::Info},
      {"GET", "/api/v1/schemas", &Api::ListSchemas},
      {"GET", "/api/v1/openapi.json", &Api::OpenApi},
      {"GET", R"(/api/v1/schemas/([A-Za-z0-9_.-]+))", &Api::GetSchema},
      {"POST", R"(/api/v1/work/(\d+)/start)", &Api::WorkStart},
      {"POST", R"(/api/v1/work/(\d+)/progress)", &Api::WorkProgress},
      {"POST", R"(/api/v1/work/(\d+)/checkpoints)", &Api::WorkCheckpoint, true},
      {"POST", R"(/api/v1/work/(\d+)/episode-log)", &Api::WorkPutEpisodeLog, true},
      {"GET", R"(/api/v1/work/(\d+)/episode-log)", &Api::WorkGetEpisodeLog},
      {"POST", R"(/api/v1/work/(\d+)/recordings)", &Api::WorkRecording, true},
      {"POST", R"(/api/v1/work/(\d+)/finish)", &Api::WorkFinish},
      {"GET", "/healthz", &Api::Health},
      {"GET", "/metrics", &Api::Prometheus},
      {"GET", "/api/.*", &Api::NoRoute},
      {"GET", "/.*", &Api::Static},
      // Whatever the routes above do not serve, for every method httplib dispatches.
      {"POST", "/.*", &Api::NoRoute},
      {"PUT", "/.*", &Api::NoRoute},
      {"PATCH", "/.*", &Api::NoRoute},
      {"DELETE", "/.*", &Api::NoRoute},
      {"OPTIONS", "/.*", &Api::NoRoute},
  };
  return kRoutes;
}

std::string Api::RouteTemplate(const Route& route) {
  if (route.handler == &Api::NoRoute) return "";
  if (route.handler == &Api::Static) return "/{path}";
  std::string out = route.pattern;
  static const std::string kId = R"((\d+))";
  for (size_t at; (at = out.find(kId)) != std::string::npos;) out.replace(at, kId.size(), "{id}");
  // Any other capture (no nested groups in our patterns) is a name.
  for (size_t at; (at = out.find('(')) != std::string::npos;) {
    const size_t close = out.find(')', at);
    if (close == std::string::npos) break;
    out.replace(at, close - at + 1, "{name}");
  }
  return out;
}

std::vector<Api::RouteName> Api::DocumentedRoutes() {
  std::vector<RouteName> out;
  for (const Route& route : Routes()) {
    if (route.handler == &Api::NoRoute || route.handler == &Api::Static) continue;
    out.push_back({route.method, RouteTemplate(route)});
  }
  return out;
}

std::string Api::AllowedMethods(const std::string& path) {
  static const std::vector<Route>& routes = Routes();
  static const std::vector<std::regex> patterns = [] {
    std::vector<std::regex> out;
    for (const Route& route : routes) out.emplace_back(route.pattern);
    return out;
  }();
  // As httplib dispatches: per method, the first route whose pattern matches the whole path.
  std::set<std::string> decided, allowed;
  for (size_t i = 0; i < routes.size(); ++i) {
    if (decided.count(routes[i].method) || !std::regex_match(path, patterns[i])) continue;
    decided.insert(routes[i].method);
    if (routes[i].handler != &Api::NoRoute) allowed.insert(routes[i].method);
  }
  std::string allow;
  for (const char* method : {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"}) {
    // httplib serves HEAD with the GET route.
    if (!allowed.count(std::string(method) == "HEAD" ? "GET" : method)) continue;
    if (!allow.empty()) allow += ", ";
    allow += method;
  }
  return allow;
}

void Api::Register(httplib::Server& server) {
  const std::vector<Route>& routes = Routes();
  for (size_t index = 0; index < routes.size(); ++index) {
    const Route& route = routes[index];
    size_t limit = route.upload ? options_.upload_limit : options_.body_limit;
    auto handler = [this, h = route.handler, limit, index](const httplib::Request& req,
                                                           httplib::Response& res) {
      RequestMetrics::NoteRoute(index);
      Wrap(h, limit, req, res);
    };
    const std::string method = route.method;
    if (method == "GET") server.Get(route.pattern, handler);
    if (method == "POST") server.Post(route.pattern, handler);
    if (method == "PUT") server.Put(route.pattern, handler);
    if (method == "PATCH") server.Patch(route.pattern, handler);
    if (method == "DELETE") server.Delete(route.pattern, handler);
    if (method == "OPTIONS") server.Options(route.pattern, handler);
  }
  // httplib's own limit is the larger one; CheckRequest and Wrap hold each route to its own.
  server.set_payload_max_length(std::max(options_.body_limit, options_.upload_limit));
  GuardOptions guard{options_.token, options_.server_names, options_.allowed_origins,
                     options_.body_limit, options_.upload_limit};
  // Before routing (and before the body is read): Host, framing, Origin, token, Content-Type.
  server.set_pre_routing_handler([guard](const httplib::Request& req, httplib::Response& res) {
    return PreRoute(guard, req, res) ? httplib::Server::HandlerResponse::Handled
                                     : httplib::Server::HandlerResponse::Unhandled;
  });
  server.set_exception_handler(LastResort);
  // httplib calls this for every response >= 400; the errors it produces itself (a bad request
  // line, an unparsable Range) get the same body as ours.
  server.set_error_handler([this](const httplib::Request&, httplib::Response& res) {
    if (!res.body.empty()) return;
    std::string code = res.status == 413 ? "body_too_large" : "http_error";
    std::string message =
        res.status == 413 ? "request body exceeds " + std::to_string(options_.body_limit) + " bytes"
                          : "HTTP status " + std::to_string(res.status);
    SetError(res, res.status, code, message);
  });
  // After each response is written, with the status sent: the access line, then the request
  // counters of /metrics (which forget the thread's request).
  server.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
    LogAccess(req, res);
    requests_->Record(req.method, res.status);
  });
}

void Api::Wrap(Handler handler, size_t body_limit, const httplib::Request& req,
               httplib::Response& res) {
  try {
    if (req.body.size() > body_limit) {
      throw ApiError(413, "body_too_large",
                     "request body exceeds " + std::to_string(body_limit) + " bytes");
    }
    (this->*handler)(req, res);
  } catch (const ApiError& e) {
    SetError(res, e.status, e.code, e.what(), e.field);
  } catch (const json::exception&) {
    // A body field of the wrong type or range that a handler read without checking.
    SetError(res, 400, "invalid_body", "a field of the body has the wrong type or is out of range");
  } catch (const DbError& e) {
    log::Error("storage error", {{"method", req.method},
                                 {"path", BriefText(req.path)},
                                 {"error", BriefText(e.what(), 200)}});
    res.set_header("Retry-After", "1");
    SetError(res, 503, "storage_error", "the database is busy or failing; try again");
  } catch (const std::exception& e) {
    log::Error("internal error", {{"method", req.method},
                                  {"path", BriefText(req.path)},
                                  {"error", BriefText(e.what(), 200)}});
    SetError(res, 500, "internal", "internal error; the daemon's log has the details");
  } catch (...) {
    SetError(res, 500, "internal", "internal error; the daemon's log has the details");
  }
}

Job Api::MustGetJob(const httplib::Request& req) {
  int64_t id = PathId(req);
  auto job = store_.Get(id);
  if (!job) throw ApiError(404, "not_found", "job " + std::to_string(id) + " does not exist");
  return *job;
}

json Api::JobJson(const Job& job, bool detailed) {
  const double now = NowSeconds();
  std::optional<ChildrenSummary> children;
  if (job.kind == "ablation") children = store_.Children(job.id, now);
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
              {"created_at", job.created_at},
              {"started_at", job.started_at ? json(*job.started_at) : json()},
              {"finished_at", job.finished_at ? json(*job.finished_at) : json()},
              {"updated_at", job.updated_at},
              {"source_checkpoint", SourceCheckpoint(job)}};
  if (detailed) {
    out["depends_on"] = job.depends_on;
    out["children"] = job.children;
    // Where a Slurm executor ran it: every Slurm job of every attempt (result.slurm).
    if (auto runs = store_.SlurmRuns(job.id); !runs.empty()) {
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
  std::optional<int64_t> id;
  if (job.kind == "eval") id = IdIn(job.spec);
  if (job.kind == "target") {
    id = job.result.is_object() ? IdIn(job.result.value("prior_checkpoint", json())) : std::nullopt;
    if (!id) id = IdIn(job.spec.value("prior", json()));
  }
  if (!id) return nullptr;
  auto row = store_.GetCheckpoint(*id);
  if (!row) return {{"id", *id}};
  return {{"id", row->id}, {"job_id", row->job_id}, {"step", row->step}, {"kind", row->kind}};
}

void Api::SubmitJob(const httplib::Request& req, httplib::Response& res) {
  json spec = ParseJsonBody(req.body);
  SpecContext context;
  context.job_kind = [this](int64_t id) -> std::optional<std::string> {
    auto job = store_.Get(id);
    if (!job) return std::nullopt;
    return job->kind;
  };
  context.checkpoint_exists = [this](int64_t id) { return store_.GetCheckpoint(id).has_value(); };
  auto validated = ValidateSpec(spec, runner_, context, options_.limits);
  if (auto* error = std::get_if<SpecError>(&validated)) {
    throw ApiError(400, "invalid_spec",
                   (error->field.empty() ? "" : error->field + ": ") + error->message,
                   error->field);
  }
  ValidatedSpec& v = std::get<ValidatedSpec>(validated);
  // What each learning job will run, so that a study's progress counts it from submission.
  auto count_steps = [this](NewJob& job) {
    if (job.kind == "prior" || job.kind == "target") job.steps_total = runner_.TotalSteps(job.spec);
  };
  count_steps(v.root);
  for (NewJob& child : v.children) count_steps(child);
  // A cap on what waits to run (a resubmission with a known Idempotency-Key adds nothing, but is
  // refused the same when the queue is full: the check needs no lookup).
  int64_t pending = 0;
  for (const auto& [state, n] : store_.CountByState()) {
    if (state == "waiting" || state == "queued") pending += n;
  }
  const int64_t adding = 1 + static_cast<int64_t>(v.children.size());
  if (pending + adding > options_.max_queued) {
    res.set_header("Retry-After", "60");
    throw ApiError(429, "queue_full",
                   "the daemon holds " + std::to_string(pending) + " waiting or queued jobs; " +
                       "this submission adds " + std::to_string(adding) + " and the limit is " +
                       std::to_string(options_.max_queued) + " (--max-queued)");
  }
  if (req.has_header("Idempotency-Key")) {
    std::string key = req.get_header_value("Idempotency-Key");
    if (key.empty() || key.size() > 200) {
      throw ApiError(400, "invalid_header", "Idempotency-Key: must be 1 to 200 characters",
                     "Idempotency-Key");
    }
    v.root.idempotency_key = key;
  }
  Store::Submitted submitted;
  try {
    submitted = store_.Submit(v.root, v.children);
  } catch (const std::invalid_argument& e) {
    throw ApiError(400, "invalid_spec", e.what(), "depends_on");
  }
  Job job = *store_.Get(submitted.id);
  if (!submitted.created && job.spec != v.root.spec) {
    throw ApiError(409, "idempotency_conflict",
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
  static const std::vector<std::string> kStates = {"waiting",   "queued", "running",
                                                   "succeeded", "failed", "cancelled"};
  static const std::vector<std::string> kKinds = {"prior", "target", "ablation", "eval"};
  JobFilter filter;
  if (req.has_param("state")) {
    filter.state = req.get_param_value("state");
    if (std::find(kStates.begin(), kStates.end(), *filter.state) == kStates.end()) {
      throw ApiError(400, "invalid_parameter",
                     "state: must be one of waiting, queued, running, succeeded, failed, "
                     "cancelled, got \"" +
                         BriefText(*filter.state) + "\"",
                     "state");
    }
  }
  if (req.has_param("kind")) {
    filter.kind = req.get_param_value("kind");
    if (std::find(kKinds.begin(), kKinds.end(), *filter.kind) == kKinds.end()) {
      throw ApiError(400, "invalid_parameter",
                     "kind: must be one of prior, target, ablation, eval, got \"" +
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
  std::vector<Job> list = store_.List(filter);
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
  SendJson(res, 200, JobJson(MustGetJob(req), true));
}

void Api::CancelJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  ActionResult r = store_.Cancel(id);
  if (r == ActionResult::kNotFound)
    throw ApiError(404, "not_found", "job " + std::to_string(id) + " does not exist");
  if (r == ActionResult::kConflict) {
    throw ApiError(409, "conflict", "job " + std::to_string(id) + " has already finished");
  }
  if (workers_) workers_->Wake();  // a remote executor cancels the job's batch job
  const Job job = *store_.Get(id);
  // A job that was not running is cancelled at once; a running one when its worker stops.
  log::Info("job cancel requested", {{"id", id}, {"state", job.state}});
  if (job.finished_at) LogEnded(store_, id);
  SendJson(res, 200, JobJson(job, true));
}

void Api::RetryJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  ActionResult r = store_.Retry(id);
  if (r == ActionResult::kNotFound)
    throw ApiError(404, "not_found", "job " + std::to_string(id) + " does not exist");
  if (r == ActionResult::kConflict) {
    throw ApiError(409, "conflict",
                   "job " + std::to_string(id) + " is not failed or cancelled; only those retry");
  }
  log::Info("job retried", {{"id", id}});
  if (workers_) workers_->Wake();
  SendJson(res, 200, JobJson(*store_.Get(id), true));
}

void Api::DeleteJob(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  std::vector<std::string> files;
  ActionResult r = store_.Delete(id, &files);
  if (r == ActionResult::kNotFound)
    throw ApiError(404, "not_found", "job " + std::to_string(id) + " does not exist");
  if (r == ActionResult::kConflict) {
    throw ApiError(409, "conflict",
                   "job " + std::to_string(id) +
                       " (or a child) has not finished, or an unfinished job depends on it");
  }
  // The rows are gone; the files follow (a crash here leaves only unreferenced files).
  std::error_code ec;
  for (const std::string& f : files) std::filesystem::remove(options_.data_dir / f, ec);
  std::filesystem::remove_all(options_.data_dir / "checkpoints" / std::to_string(id), ec);
  res.status = 204;
}

void Api::NoRoute(const httplib::Request& req, httplib::Response& res) {
  const std::string allow = AllowedMethods(req.path);
  if (allow.empty()) {
    throw ApiError(404, "not_found", "no route for " + req.method + " " + BriefText(req.path));
  }
  res.set_header("Allow", allow);
  throw ApiError(405, "method_not_allowed",
                 req.method + " is not a method of " + BriefText(req.path) + "; it has " + allow);
}

}  // namespace needlerl::server
