// The HTTP API under /api/v1, /healthz, /metrics and the static dashboard from web/.
//
// Every route is registered in one table (Api::Routes); every handler runs inside one wrapper
// that maps exceptions to a status and the shared error body
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
// A path that some route serves, asked with a method none does, is 405 with an Allow header
// naming the methods that are (HEAD wherever GET is; OPTIONS only as a CORS preflight).
// With a token configured, every /api request needs "Authorization: Bearer <token>".
//
// Thread safety: an Api serves concurrent requests (httplib's thread pool); its state is the
// thread-safe Store, the WorkerPool and atomic counters.
#ifndef NEEDLERL_SERVER_HTTP_API_H_
#define NEEDLERL_SERVER_HTTP_API_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/request_metrics.h"
#include "server/runner.h"
#include "server/spec.h"
#include "server/static_files.h"
#include "server/store.h"

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace needlerl::server {

class Executor;

inline constexpr const char* kServerVersion = "0.1.0";

// Thrown by handlers; the wrapper turns it into the error body with this status.
class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string code, const std::string& message, std::string field = "")
      : std::runtime_error(message),
        status(status),
        code(std::move(code)),
        field(std::move(field)) {}
  int status;
  std::string code;
  std::string field;
};

struct ApiOptions {
  std::string token;                         // empty: no authentication
  std::vector<std::string> server_names;     // Host names besides IPs and localhost (http_guard.h)
  std::vector<std::string> allowed_origins;  // origins that may change state besides our own
  std::filesystem::path data_dir;
  std::filesystem::path web_dir;
  size_t body_limit = 1 << 20;            // bytes of a request body
  size_t upload_limit = size_t{1} << 28;  // bytes of a batch step's upload (checkpoint, log chunk)
  double work_lease_s = 60;               // a batch step's lease, renewed by its heartbeats
  SpecLimits limits;
  std::chrono::milliseconds sse_poll{250};
  int max_streams = 256;            // event streams open at once; beyond, 503 + Retry-After
  int max_streams_per_client = 32;  // ... from one client address
  int max_queued = 1000;            // jobs waiting or queued; a submission beyond is 429
  size_t keep_checkpoints = 5;      // periodic checkpoints kept per job (besides best and final)
};

class Api {
 public:
  Api(Store& store, JobRunner& runner, Executor* workers, ApiOptions options);

  // Registers every route, the authentication check and the error handler on `server`.
  void Register(httplib::Server& server);
  // Ends open event streams (for shutdown).
  void StopStreams() { stopping_ = true; }

  // A route as the OpenAPI document (server/openapi.json) names it: "GET" and
  // "/api/v1/jobs/{id}".
  struct RouteName {
    std::string method, path;
  };
  // Every route of Routes() but the catch-alls (NoRoute, Static), by template: what the document
  // must describe, no more and no less.
  static std::vector<RouteName> DocumentedRoutes();

 private:
  using Handler = void (Api::*)(const httplib::Request&, httplib::Response&);
  struct Route {
    const char* method;
    const char* pattern;
    Handler handler;
    bool upload = false;  // the body may be up to upload_limit instead of body_limit
  };
  // The whole API: for each method httplib takes the first route whose pattern matches.
  static const std::vector<Route>& Routes();
  // A route's template for /metrics and the OpenAPI document, from its pattern:
  // "/api/v1/jobs/{id}" for "/api/v1/jobs/(\d+)", "{name}" for any other capture
  // ("/api/v1/schemas/{name}"), "/{path}" for the static files; empty for the NoRoute catch-alls.
  static std::string RouteTemplate(const Route& route);
  // The methods with a route for `path` other than NoRoute, as an Allow value ("GET, HEAD,
  // POST"); empty when there is none.
  static std::string AllowedMethods(const std::string& path);
  void Wrap(Handler handler, size_t body_limit, const httplib::Request& req,
            httplib::Response& res);
  // The access line of a request whose response has been written (http_access.cc): method,
  // route template, path, status, bytes, ms and client, at info (health checks, scrapes and
  // batch steps' progress reports at debug, server errors at warn). An event stream's line is
  // written when it ends, with the bytes it sent.
  void LogAccess(const httplib::Request& req, const httplib::Response& res) const;

  void SubmitJob(const httplib::Request& req, httplib::Response& res);
  void ListJobs(const httplib::Request& req, httplib::Response& res);
  void GetJob(const httplib::Request& req, httplib::Response& res);
  void CancelJob(const httplib::Request& req, httplib::Response& res);
  void RetryJob(const httplib::Request& req, httplib::Response& res);
  void DeleteJob(const httplib::Request& req, httplib::Response& res);
  void JobMetrics(const httplib::Request& req, httplib::Response& res);
  void JobEvents(const httplib::Request& req, httplib::Response& res);
  void JobCheckpoints(const httplib::Request& req, httplib::Response& res);
  void DownloadCheckpoint(const httplib::Request& req, httplib::Response& res);
  void JobReport(const httplib::Request& req, httplib::Response& res);
  void JobEpisodes(const httplib::Request& req, httplib::Response& res);
  void Info(const httplib::Request& req, httplib::Response& res);
  // The JSON Schemas of schema/ (json_schema.h): their names, and one by file name.
  void ListSchemas(const httplib::Request& req, httplib::Response& res);
  void GetSchema(const httplib::Request& req, httplib::Response& res);
  void Health(const httplib::Request& req, httplib::Response& res);
  void Prometheus(const httplib::Request& req, httplib::Response& res);
  // The OpenAPI document (openapi.h), with a strong ETag.
  void OpenApi(const httplib::Request& req, httplib::Response& res);
  void Static(const httplib::Request& req, httplib::Response& res);
  // What no route serves: 405 with Allow when another method of the path has a route, else 404.
  void NoRoute(const httplib::Request& req, httplib::Response& res);

  // The batch step's routes under /api/v1/work/{id}/ (http_work.cc).
  void WorkStart(const httplib::Request& req, httplib::Response& res);
  void WorkProgress(const httplib::Request& req, httplib::Response& res);
  void WorkCheckpoint(const httplib::Request& req, httplib::Response& res);
  void WorkPutEpisodeLog(const httplib::Request& req, httplib::Response& res);
  void WorkGetEpisodeLog(const httplib::Request& req, httplib::Response& res);
  void WorkRecording(const httplib::Request& req, httplib::Response& res);
  void WorkFinish(const httplib::Request& req, httplib::Response& res);
  // The fence a work request carries (X-Needlerl-Owner, X-Needlerl-Attempt), renewed; 409 when
  // it no longer holds. `cancel_requested` is set from the job.
  Claim WorkClaim(const httplib::Request& req, bool* cancel_requested = nullptr);

  Job MustGetJob(const httplib::Request& req);
  nlohmann::json JobJson(const Job& job, bool detailed);
  // The checkpoint `job` starts from, for the dashboard's lineage links: a target's prior
  // checkpoint (the one chosen when it ran, else one its spec names), an eval's checkpoint, as
  // {"id", "job_id", "step", "kind"} (only "id" when the checkpoint is gone); null otherwise.
  nlohmann::json SourceCheckpoint(const Job& job);

  Store& store_;
  JobRunner& runner_;
  Executor* workers_;
  ApiOptions options_;
  std::atomic<bool> stopping_{false};
  std::unique_ptr<RequestMetrics> requests_;  // by route as Routes() lists them
  std::vector<std::string> route_templates_;  // RouteTemplate of each of Routes()
  std::atomic<int64_t> jobs_submitted_{0};
  StaticFiles static_files_;   // web/'s files, read and compressed once (thread-safe)
  std::mutex episode_log_mu_;  // serializes writes of uploaded episode logs
  std::mutex streams_mu_;
  int streams_open_ = 0;                          // GUARDED_BY(streams_mu_)
  std::map<std::string, int> streams_by_client_;  // GUARDED_BY(streams_mu_)
  // A slot for one event stream of `client`, released when the returned handle is destroyed;
  // nothing when a cap is reached.
  std::shared_ptr<void> AcquireStream(const std::string& client);
};

// Writes the error body with `status` into `res`.
void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field = "");

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_API_H_
