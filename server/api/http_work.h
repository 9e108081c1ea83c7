// The worker protocol: the routes a batch step (`needlerl work`, the Slurm executor's job) uses,
// under /api/v1/work/{id}/. The public API (http_api.h) registers them beside its own, behind the
// same guard (token, Host, Origin, limits) and wrapper (http_route.h).
//
// A step starts by asking for its claim; every later request carries the claim's fence in the
// headers X-Needlerl-Owner and X-Needlerl-Attempt and renews the lease. A request whose fence no
// longer holds (the job was requeued, cancelled or claimed again) is answered 409 lease_lost,
// and the step stops.
//
// Thread safety: a WorkApi serves concurrent requests (httplib's thread pool); its state is the
// thread-safe Store and a mutex that serializes writes of uploaded episode logs.
#ifndef NEEDLERL_SERVER_HTTP_WORK_H_
#define NEEDLERL_SERVER_HTTP_WORK_H_

#include <cstddef>
#include <filesystem>
#include <mutex>
#include <vector>

#include "server/exec/attempt.h"
#include "server/http/http_route.h"
#include "server/store/store.h"

namespace needlerl::server {

class Executor;

struct WorkApiOptions {
  std::filesystem::path data_dir;  // checkpoints/ and episodes/ are written under it
  double lease_s = 60;             // a batch step's lease, renewed by its heartbeats
  size_t keep_checkpoints = 5;     // periodic checkpoints kept per job (besides best and final)
};

class WorkApi {
 public:
  // `workers`, when there is one, is woken when a step finishes.
  WorkApi(Store& store, Executor* workers, WorkApiOptions options);

  // The protocol's routes, in the order they are registered.
  static const std::vector<Route<WorkApi>>& Routes();
  // Registers Routes() on `server` as routes `index`, `index` + 1, ... of the daemon's table
  // (http_route.h); returns the index after the last.
  size_t Register(httplib::Server& server, size_t index, const BodyLimits& limits);

 private:
  // POST start: the claim (owner, attempt), the spec and what the step resumes or starts from.
  void Start(const httplib::Request& req, httplib::Response& res);
  // POST progress: steps and metric points; answers whether a cancellation was asked.
  void Progress(const httplib::Request& req, httplib::Response& res);
  // POST checkpoints: a checkpoint's bytes, checked against their sha256.
  void Checkpoint(const httplib::Request& req, httplib::Response& res);
  // POST and GET episode-log: bytes of the log at an offset; the whole log.
  void PutEpisodeLog(const httplib::Request& req, httplib::Response& res);
  void GetEpisodeLog(const httplib::Request& req, httplib::Response& res);
  // POST recordings: one recorded episode.
  void Recording(const httplib::Request& req, httplib::Response& res);
  // POST finish: the step's outcome (succeeded, failed, stopped).
  void Finish(const httplib::Request& req, httplib::Response& res);
  // The fence a work request carries (X-Needlerl-Owner, X-Needlerl-Attempt), renewed; 409 when
  // it no longer holds. `cancel_requested` is set from the job. The claim's kind and spec are
  // left empty (only Finish needs them, and reads them).
  Claim HeldClaim(const httplib::Request& req, bool* cancel_requested = nullptr);
  // The store as the attempt's channel (attempt.h): a stopped step was interrupted.
  StoreChannel Channel(const Claim& claim) const;

  Store& store_;
  Executor* workers_;
  WorkApiOptions options_;
  std::mutex episode_log_mu_;  // serializes writes of uploaded episode logs
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HTTP_WORK_H_
