#include "server/http_api.h"

#include <httplib.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "server/executor.h"
#include "server/http_util.h"

namespace needlerl::server {

using nlohmann::json;

void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field) {
  json body = {{"error", {{"code", code}, {"message", message}}}};
  if (!field.empty()) body["error"]["field"] = field;
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

Api::Api(Store& store, JobRunner& runner, Executor* workers, ApiOptions options)
    : store_(store), runner_(runner), workers_(workers), options_(std::move(options)) {}

namespace {

// Constant-time comparison, so the token cannot be guessed byte by byte from response times.
bool SameToken(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

void Api::Register(httplib::Server& server) {
  struct Route {
    const char* method;
    const char* pattern;
    Handler handler;
    bool upload = false;  // the body may be up to upload_limit instead of body_limit
  };
  // The whole API, in one place.
  static const Route kRoutes[] = {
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
      {"POST", R"(/api/v1/work/(\d+)/start)", &Api::WorkStart},
      {"POST", R"(/api/v1/work/(\d+)/progress)", &Api::WorkProgress},
      {"POST", R"(/api/v1/work/(\d+)/checkpoints)", &Api::WorkCheckpoint, true},
      {"POST", R"(/api/v1/work/(\d+)/episode-log)", &Api::WorkPutEpisodeLog, true},
      {"GET", R"(/api/v1/work/(\d+)/episode-log)", &Api::WorkGetEpisodeLog},
      {"POST", R"(/api/v1/work/(\d+)/recordings)", &Api::WorkRecording, true},
      {"POST", R"(/api/v1/work/(\d+)/finish)", &Api::WorkFinish},
      {"GET", "/healthz", &Api::Health},
      {"GET", "/metrics", &Api::Prometheus},
      {"GET", "/api/.*", &Api::NotFound},
      {"POST", "/.*", &Api::NotFound},
      {"DELETE", "/.*", &Api::NotFound},
      {"GET", "/.*", &Api::Static},
  };
  for (const Route& route : kRoutes) {
    size_t limit = route.upload ? options_.upload_limit : options_.body_limit;
    auto handler = [this, h = route.handler, limit](const httplib::Request& req,
                                                    httplib::Response& res) {
      Wrap(h, limit, req, res);
    };
    std::string method = route.method;
    if (method == "GET") server.Get(route.pattern, handler);
    if (method == "POST") server.Post(route.pattern, handler);
    if (method == "DELETE") server.Delete(route.pattern, handler);
  }
  // httplib's own limit is the larger one; Wrap holds every other route to body_limit.
  server.set_payload_max_length(std::max(options_.body_limit, options_.upload_limit));
  // Every /api request carries the bearer token when one is configured.
  server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (options_.token.empty() || req.path.rfind("/api/", 0) != 0) {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0 && SameToken(auth.substr(7), options_.token)) {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    res.set_header("WWW-Authenticate", "Bearer");
    SetError(res, 401, "unauthorized",
             "a valid 'Authorization: Bearer <token>' header is required");
    return httplib::Server::HandlerResponse::Handled;
  });
  // httplib calls this for every response >= 400; the errors it produces itself (an oversized
  // body, a bad request line) get the same body as ours.
  server.set_error_handler([this](const httplib::Request&, httplib::Response& res) {
    CountResponse(res.status);
    if (!res.body.empty()) return;
    std::string code = res.status == 413 ? "body_too_large" : "http_error";
    std::string message =
        res.status == 413 ? "request body exceeds " + std::to_string(options_.body_limit) + " bytes"
                          : "HTTP status " + std::to_string(res.status);
    SetError(res, res.status, code, message);
  });
}

void Api::CountResponse(int status) {
  std::lock_guard<std::mutex> lock(counts_mu_);
  ++responses_by_status_[status];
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
  } catch (const json::parse_error& e) {
    SetError(res, 400, "malformed_json",
             std::string("request body is not valid JSON: ") + e.what());
  } catch (const DbError& e) {
    SetError(res, 503, "storage_error", e.what());
  } catch (const std::exception& e) {
    SetError(res, 500, "internal", e.what());
  }
  if (res.status < 400) CountResponse(res.status);
}

Job Api::MustGetJob(const httplib::Request& req) {
  int64_t id = PathId(req);
  auto job = store_.Get(id);
  if (!job) throw ApiError(404, "not_found", "job " + std::to_string(id) + " does not exist");
  return *job;
}

json Api::JobJson(const Job& job, bool detailed) {
  int64_t done = job.steps_done, total = job.steps_total;
  if (detailed && job.kind == "ablation" && !job.children.empty()) {
    JobFilter filter;
    filter.parent_id = job.id;
    filter.limit = 10000;
    done = total = 0;
    for (const Job& child : store_.List(filter)) {
      done += child.steps_done;
      total += child.steps_total;
    }
  }
  json progress = {
      {"steps_done", done}, {"steps_total", total}, {"fraction", nullptr}, {"eta_s", nullptr}};
  if (total > 0) {
    double fraction = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
    progress["fraction"] = fraction;
    if (job.state == "running" && job.started_at && fraction > 0) {
      double elapsed = NowSeconds() - *job.started_at;
      progress["eta_s"] = elapsed / fraction * (1.0 - fraction);
    }
  }
  json out = {{"id", job.id},
              {"kind", job.kind},
              {"name", job.name},
              {"state", job.state},
              {"priority", job.priority},
              {"parent_id", job.parent_id ? json(*job.parent_id) : json()},
              {"attempts", job.attempts},
              {"max_attempts", job.max_attempts},
              {"cancel_requested", job.cancel_requested},
              {"progress", progress},
              {"spec", job.spec},
              {"result", job.result},
              {"error", job.error_reason ? json{{"reason", *job.error_reason},
                                                {"message", job.error_message.value_or("")}}
                                         : json()},
              {"created_at", job.created_at},
              {"started_at", job.started_at ? json(*job.started_at) : json()},
              {"finished_at", job.finished_at ? json(*job.finished_at) : json()},
              {"updated_at", job.updated_at}};
  if (detailed) {
    out["depends_on"] = job.depends_on;
    out["children"] = job.children;
  }
  return out;
}

void Api::SubmitJob(const httplib::Request& req, httplib::Response& res) {
  json spec = json::parse(req.body);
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
                         *filter.state + "\"",
                     "state");
    }
  }
  if (req.has_param("kind")) {
    filter.kind = req.get_param_value("kind");
    if (std::find(kKinds.begin(), kKinds.end(), *filter.kind) == kKinds.end()) {
      throw ApiError(
          400, "invalid_parameter",
          "kind: must be one of prior, target, ablation, eval, got \"" + *filter.kind + "\"",
          "kind");
    }
  }
  filter.parent_id = QueryInt(req, "parent", 1, INT64_MAX);
  filter.after = QueryInt(req, "after", 1, INT64_MAX);
  filter.limit = static_cast<int>(QueryInt(req, "limit", 1, 500).value_or(50));
  json jobs = json::array();
  std::vector<Job> list = store_.List(filter);
  for (const Job& job : list) jobs.push_back(JobJson(job, false));
  json next = list.size() == static_cast<size_t>(filter.limit) ? json(list.back().id) : json();
  SendJson(res, 200, {{"jobs", jobs}, {"next_after", next}});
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
  SendJson(res, 200, JobJson(*store_.Get(id), true));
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

void Api::NotFound(const httplib::Request& req, httplib::Response&) {
  throw ApiError(404, "not_found", "no route for " + req.method + " " + req.path);
}

}  // namespace needlerl::server
