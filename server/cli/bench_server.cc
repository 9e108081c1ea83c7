// `needlerl bench server`: a daemon in process on a free loopback port with a fresh data
// directory, measured over HTTP: a downsampled query of a 1M-point series (beside a plain SQLite
// scan of the same points, the machine's yardstick), job submission
// latency, and GET /jobs/{id} and /healthz while two jobs train, from 1 and 64 clients, each on
// fresh connections and on kept-alive ones (the daemon's own GuardedServer, as it serves).
#include <httplib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "server/api/http_api.h"
#include "server/cli/commands.h"
#include "server/common/data_paths.h"
#include "server/common/log.h"
#include "server/exec/workers.h"
#include "server/http/httplib_adapter.h"
#include "server/jobs/runner.h"
#include "server/store/store.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}

// Writes `n` points of one series for a job, in batches, as a worker would.
int64_t SeedSeries(Store& store, int64_t n) {
  NewJob holder;
  holder.kind = "prior";
  holder.spec = {{"kind", "prior"}, {"bench", true}};
  holder.priority = 1000;
  int64_t id = store.queue().Submit(holder)->id;
  Claim claim = *store.queue().ClaimNext("bench:seed", 600);
  std::vector<MetricRow> batch;
  for (int64_t step = 0; step < n; ++step) {
    batch.push_back({"train/critic_loss", step, std::sin(static_cast<double>(step) * 1e-4)});
    if (batch.size() == 50000) {
      store.results().WriteProgress(claim, step, n, batch);
      batch.clear();
    }
  }
  store.results().WriteProgress(claim, n, n, batch);
  store.queue().Finish(claim, Ending::kSucceeded, {{"bench", true}});
  return id;
}

// GET `path` from `clients` concurrent clients for `duration`: each on one kept-alive connection,
// or (fresh) on a new connection per request.
json ConcurrentGets(int port, const std::string& path, int clients, bool kept_alive,
                    std::chrono::seconds duration) {
  std::vector<std::vector<double>> latencies(clients);
  std::atomic<int64_t> errors{0};
  std::vector<std::thread> threads;
  auto end = Clock::now() + duration;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      std::optional<httplib::Client> client;
      while (Clock::now() < end) {
        if (!client) {
          client.emplace("127.0.0.1", port);
          client->set_keep_alive(kept_alive);
        }
        auto t0 = Clock::now();
        auto res = client->Get(path);
        latencies[c].push_back(Ms(Clock::now() - t0));
        if (!res || res->status != 200) ++errors;
        if (!kept_alive) client.reset();
      }
    });
  }
  for (auto& t : threads) t.join();
  std::vector<double> all;
  for (auto& l : latencies) all.insert(all.end(), l.begin(), l.end());
  double seconds = static_cast<double>(duration.count());
  return {{"clients", clients},
          {"connections", kept_alive ? "kept_alive" : "fresh_each_request"},
          {"requests", all.size()},
          {"requests_per_s", static_cast<double>(all.size()) / seconds},
          {"p50_ms", Percentile(all, 0.5)},
          {"p99_ms", Percentile(all, 0.99)},
          {"errors", errors.load()}};
}

// GET /api/v1/jobs/{id} and /healthz, fresh and kept alive: one client (the latency a
// researcher's script sees) and 64 at once; the kept-alive figures beside the fresh ones, so
// that a kept-alive penalty (a response waiting on the client's delayed ACK) shows.
json MeasureGets(int port, int64_t job_id) {
  const std::string job = "/api/v1/jobs/" + std::to_string(job_id);
  json out;
  for (const auto& [name, path] :
       {std::pair{"get_job", job}, std::pair{"healthz", std::string("/healthz")}}) {
    for (bool kept_alive : {false, true}) {
      const std::string key = std::string(name) + (kept_alive ? "_kept_alive" : "_fresh");
      out[key + "_1_client"] = ConcurrentGets(port, path, 1, kept_alive, std::chrono::seconds(2));
      out[key + "_64_clients"] =
          ConcurrentGets(port, path, 64, kept_alive, std::chrono::seconds(4));
    }
  }
  out["kept_alive_over_fresh_p50_1_client"] =
      out["get_job_kept_alive_1_client"]["p50_ms"].get<double>() /
      std::max(1e-6, out["get_job_fresh_1_client"]["p50_ms"].get<double>());
  out["targets"] = {{"kept_alive_p50_ms", 1},
                    {"kept_alive_p99_ms", 10},
                    {"get_job_requests_per_s", 5000},
                    {"clients", 64}};
  return out;
}

// The downsampled query of the 1M-point series over HTTP, beside the yardstick: reading every
// point of the same series straight from SQLite, which a query that scans the series cannot
// beat (each the median of 5).
json MeasureMetricQuery(httplib::Client& client, Store& store, int64_t series_job) {
  std::vector<double> query_ms;
  size_t points = 0;
  for (int i = 0; i < 5; ++i) {
    auto q0 = Clock::now();
    auto res = client.Get("/api/v1/jobs/" + std::to_string(series_job) +
                          "/metrics?names=train/critic_loss&max_points=1000");
    query_ms.push_back(Ms(Clock::now() - q0));
    if (res && res->status == 200) {
      points = json::parse(res->body)["series"]["train/critic_loss"].size();
    }
  }
  std::vector<double> scan_ms;
  int64_t scanned = 0;
  for (int i = 0; i < 5; ++i) {
    auto s0 = Clock::now();
    scanned = 0;
    store.results().ScanMetrics(series_job, "train/critic_loss", 0, INT64_MAX,
                                [&](int64_t, double) { ++scanned; });
    scan_ms.push_back(Ms(Clock::now() - s0));
  }
  const double median_ms = Percentile(query_ms, 0.5), scan_median_ms = Percentile(scan_ms, 0.5);
  return {{"max_points", 1000},
          {"points_returned", points},
          {"median_ms", median_ms},
          {"max_ms", Percentile(query_ms, 1.0)},
          {"target_ms", 50},
          {"sqlite_scan_points", scanned},
          {"sqlite_scan_median_ms", scan_median_ms},
          {"ratio_to_scan", median_ms / scan_median_ms}};
}

// Two jobs that train for the rest of the benchmark; their ids. They use the learner's ODE-free
// PointReach2D task: two concurrent ODE worlds abort inside ODE's default threading (see the
// server report), and the load on the daemon is the same.
std::vector<int64_t> StartTrainers(httplib::Client& client) {
  json trainer = {{"kind", "prior"},
                  {"preset", "smoke"},
                  {"task", "PointReach2D"},
                  {"config", {{"total_steps", 2000000}}}};
  std::vector<int64_t> training;
  for (int i = 0; i < 2; ++i) {
    auto res = client.Post("/api/v1/jobs", trainer.dump(), "application/json");
    training.push_back(json::parse(res->body)["id"].get<int64_t>());
  }
  return training;
}

void CancelJobs(httplib::Client& client, const std::vector<int64_t>& ids) {
  for (int64_t id : ids)
    client.Post("/api/v1/jobs/" + std::to_string(id) + "/cancel", "", "application/json");
}

// Submission latency: 100 jobs that wait behind the trainers, cancelled afterwards.
json MeasureSubmission(httplib::Client& client) {
  std::vector<double> submit_ms;
  std::vector<int64_t> submitted;
  json queued = {{"kind", "prior"}, {"preset", "smoke"}, {"priority", -10}};
  for (int i = 0; i < 100; ++i) {
    auto s0 = Clock::now();
    auto res = client.Post("/api/v1/jobs", queued.dump(), "application/json");
    submit_ms.push_back(Ms(Clock::now() - s0));
    if (res && res->status == 201) submitted.push_back(json::parse(res->body)["id"]);
  }
  json report = {{"jobs", submitted.size()},
                 {"p50_ms", Percentile(submit_ms, 0.5)},
                 {"p99_ms", Percentile(submit_ms, 0.99)}};
  CancelJobs(client, submitted);
  return report;
}

// Starts a daemon (two workers, the API on a free loopback port) on `store`, adds its
// measurements to `report`, and stops it.
void MeasureDaemon(Store& store, JobRunner& learner, const fs::path& dir, int64_t series_job,
                   json& report) {
  WorkerOptions wopts;
  wopts.workers = 2;
  wopts.data_dir = dir;
  WorkerPool pool(store, learner, wopts);
  ApiOptions aopts;
  aopts.data_dir = dir;
  aopts.web_dir = dir / "web";
  Api api(store, learner, &pool, aopts);
  // The daemon's own server (httplib_adapter.h), as `needlerl serve` runs it.
  ConnectionOptions connections;
  connections.keep_alive_max = 1000000;
  GuardedServer http(connections);
  api.Register(http);
  int port = http.bind_to_any_port("127.0.0.1");
  std::thread listener([&] { http.listen_after_bind(); });
  pool.Start();
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(60, 0);

  report["metric_query_1m_points"] = MeasureMetricQuery(client, store, series_job);
  const std::vector<int64_t> training = StartTrainers(client);
  report["submit"] = MeasureSubmission(client);
  report["requests"] = MeasureGets(port, training[0]);
  report["requests"]["while_training"] = pool.busy();
  CancelJobs(client, training);
  api.StopStreams();
  pool.Stop();
  http.stop();
  listener.join();
}

}  // namespace

int RunBench(std::ostream& out) {
  // Its daemon's jobs are load, not news: only warnings and errors reach stderr.
  log::Init({log::Level::kWarn, log::Format::kText, nullptr});
  fs::path dir = fs::temp_directory_path() / ("needlerl-bench-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto learner = MakeLearnerRunner();
  json report;
  {
    Store store(data_paths::Database(dir).string());
    auto t0 = Clock::now();
    int64_t series_job = SeedSeries(store, 1'000'000);
    report["seed_1m_points_s"] = Ms(Clock::now() - t0) / 1000;
    MeasureDaemon(store, *learner, dir, series_job, report);
  }
  fs::remove_all(dir);
  out << report.dump(2) << "\n";
  return 0;
}

}  // namespace needlerl::server
