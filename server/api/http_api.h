// The public HTTP API: the REST API under /api/v1 (jobs, metrics, event streams, checkpoints,
// reports, episodes, schemas, info, the OpenAPI document), /healthz, /metrics and the static
// dashboard from web/. Api also registers the worker protocol under /api/v1/work (WorkApi,
// http_work.h) beside its own routes, and owns what both share on the server: the guard every
// request passes (http_guard.h), the request metrics and the access log.
//
// Every route is in one table, the daemon's (Api::Routes: this API's routes, the worker
// protocol's, then the catch-alls); every handler runs inside one wrapper (http_route.h) that
// maps exceptions to a status and the shared error body (http_error.h)
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
// A path that some route serves, asked with a method none does, is 405 with an Allow header
// naming the methods that are (HEAD wherever GET is; OPTIONS only as a CORS preflight).
// With a token configured, every /api request needs "Authorization: Bearer <token>".
//
// Thread safety: an Api serves concurrent requests (httplib's thread pool); its state is the
// thread-safe Store, the WorkerPool, atomic counters and the stream slots behind streams_mu_.
#ifndef NEEDLERL_SERVER_HTTP_API_H_
#define NEEDLERL_SERVER_HTTP_API_H_

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/api/http_work.h"
#include "server/http/http_error.h"
#include "server/http/http_route.h"
#include "server/http/request_metrics.h"
#include "server/http/static_files.h"
#include "server/jobs/cost_estimate.h"
#include "server/jobs/runner.h"
#include "server/jobs/spec.h"
#include "server/store/store.h"

namespace needlerl::server {

class Executor;

inline constexpr const char* kServerVersion = "0.1.0";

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
  int max_streams_per_client = 32;  // ... from one client (ClientAddress)
  bool trust_proxy = false;         // a client is the last address of X-Forwarded-For
  int max_queued = 1000;            // jobs waiting or queued; a submission beyond is 429
  size_t keep_checkpoints = 5;      // periodic checkpoints kept per job (besides best and final)
};

class Api {
 public:
  Api(Store& store, JobRunner& runner, Executor* workers, ApiOptions options);

  // Registers every route of the daemon (this API's and the worker protocol's), the guard, the
  // error handler and the access log on `server`.
  void Register(httplib::Server& server);
  // Ends open event streams (for shutdown).
  void StopStreams() { stopping_ = true; }

  // A route as the OpenAPI document (server/api/openapi.json) names it: "GET" and
  // "/api/v1/jobs/{id}".
  struct RouteName {
    std::string method, path;
  };
  // Every route of the daemon's table (this API's and the worker protocol's) but the catch-alls
  // (NoRoute, Static), by template: what the document must describe, no more and no less.
  static std::vector<RouteName> DocumentedRoutes();

 private:
  // This API's routes, registered before and after the worker protocol's (Routes): the REST API
  // under /api/v1, then the daemon's own (/healthz, /metrics, the dashboard's files) and the
  // catch-alls. For each method httplib takes the first route whose pattern matches.
  static const std::vector<Route<Api>>& RestRoutes();
  static const std::vector<Route<Api>>& DaemonRoutes();
  // The daemon's whole table, in the order Register registers it: RestRoutes(),
  // WorkApi::Routes(), DaemonRoutes().
  static const std::vector<RouteInfo>& Routes();
  // The methods with a route for `path` other than NoRoute, as an Allow value ("GET, HEAD,
  // POST"); empty when there is none.
  static std::string AllowedMethods(const std::string& path);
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
  // An ablation's runs and their series in one answer (the compare view of a 35-run study).
  void JobCurves(const httplib::Request& req, httplib::Response& res);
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

  // The steps of SubmitJob: the body as a validated spec, each learning job's steps counted (400
  // invalid_spec otherwise); a data directory that takes writes (507 storage_full or
  // storage_unwritable otherwise, with Retry-After).
  ValidatedSpec ValidateSubmission(const httplib::Request& req);
  void CheckStorage(httplib::Response& res);
  // POST /jobs?dry_run=true: the expansion and cost estimate of `v` (cost_estimate.h), stored
  // nowhere; ?parallel=N sets the slots its wall time assumes (default: the executor's size).
  void DryRun(const httplib::Request& req, httplib::Response& res, const ValidatedSpec& v);
  nlohmann::json JobJson(const Job& job, bool detailed);
  // The checkpoint `job` starts from, for the dashboard's lineage links: a target's prior
  // checkpoint (the one chosen when it ran, else one its spec names), an eval's checkpoint, as
  // {"id", "job_id", "step", "kind"} (only "id" when the checkpoint is gone), an eval's with the
  // "network" that made it ({"hidden_layers", "hidden_units", "precision"} of its job's config);
  // null otherwise.
  nlohmann::json SourceCheckpoint(const Job& job);

  Store& store_;
  JobRunner& runner_;
  Executor* workers_;
  ApiOptions options_;
  std::atomic<bool> stopping_{false};
  std::unique_ptr<RequestMetrics> requests_;  // by route as Routes() lists them
  std::vector<std::string> route_templates_;  // RouteTemplate of each of Routes()
  std::atomic<int64_t> jobs_submitted_{0};
  StaticFiles static_files_;  // web/'s files, read and compressed once (thread-safe)
  WorkApi work_;              // the worker protocol's routes
  CostEstimator estimator_;   // dry runs' rates, measured once per kind of trainer
  std::mutex streams_mu_;
  int streams_open_ = 0;                          // GUARDED_BY(streams_mu_)
  std::map<std::string, int> streams_by_client_;  // GUARDED_BY(streams_mu_)
  // A slot for one event stream of `client`, released when the returned handle is destroyed;
  // nothing when a cap is reached.
  std::shared_ptr<void> AcquireStream(const std::string& client);
  // Who sent `req`: with trust_proxy, the last address of its X-Forwarded-For (the one the
  // proxy in front of the daemon added; those before it are the client's word), else (or
  // without the field) the peer address.
  std::string ClientAddress(const httplib::Request& req) const;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_API_H_
