// The HTTP API under /api/v1, /healthz, /metrics and the static dashboard from web/.
//
// Every route is registered in one table (Api::Register); every handler runs inside one wrapper
// that maps exceptions to a status and the shared error body
//   {"error": {"code": "...", "message": "...", "field": "..."}}.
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
#include <mutex>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "server/runner.h"
#include "server/spec.h"
#include "server/store.h"

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace needlerl::server {

class WorkerPool;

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
  std::string token;  // empty: no authentication
  std::filesystem::path data_dir;
  std::filesystem::path web_dir;
  size_t body_limit = 1 << 20;  // bytes of a request body
  SpecLimits limits;
  std::chrono::milliseconds sse_poll{250};
};

class Api {
 public:
  Api(Store& store, JobRunner& runner, WorkerPool* workers, ApiOptions options);

  // Registers every route, the authentication check and the error handler on `server`.
  void Register(httplib::Server& server);
  // Ends open event streams (for shutdown).
  void StopStreams() { stopping_ = true; }

 private:
  using Handler = void (Api::*)(const httplib::Request&, httplib::Response&);
  void Wrap(Handler handler, const httplib::Request& req, httplib::Response& res);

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
  void Health(const httplib::Request& req, httplib::Response& res);
  void Prometheus(const httplib::Request& req, httplib::Response& res);
  void Static(const httplib::Request& req, httplib::Response& res);
  void NotFound(const httplib::Request& req, httplib::Response& res);

  Job MustGetJob(const httplib::Request& req);
  nlohmann::json JobJson(const Job& job, bool detailed);
  void CountResponse(int status);

  Store& store_;
  JobRunner& runner_;
  WorkerPool* workers_;
  ApiOptions options_;
  std::atomic<bool> stopping_{false};
  std::mutex counts_mu_;
  std::map<int, int64_t> responses_by_status_;  // GUARDED_BY(counts_mu_)
  std::atomic<int64_t> jobs_submitted_{0};
};

// Writes the error body with `status` into `res`.
void SetError(httplib::Response& res, int status, const std::string& code,
              const std::string& message, const std::string& field = "");

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_API_H_
