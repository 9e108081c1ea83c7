// Worker threads: each claims one job at a time from the store, runs it through the JobRunner,
// streams progress and metrics to the store in batches, writes checkpoints durably, and records
// the outcome fenced on its claim. Stopping asks running jobs to checkpoint and requeues them.
//
// Thread safety: Start/Wake/Stop may be called from any thread; Stop blocks until every worker
// has returned (the caller bounds the time it is willing to wait).
#ifndef NEEDLERL_SERVER_WORKERS_H_
#define NEEDLERL_SERVER_WORKERS_H_

#include <atomic>
#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "server/common/wake_loop.h"
#include "server/exec/executor.h"
#include "server/jobs/runner.h"
#include "server/store/store.h"

namespace needlerl::server {

struct WorkerOptions {
  int workers = 1;
  std::filesystem::path data_dir;  // checkpoints/ and episodes/ live here
  std::string owner_prefix = "local:";
  double lease_s = 15;  // a lease not renewed for this long is considered lost
  std::chrono::milliseconds flush_every{500};  // metric/progress batches and lease renewals
  std::chrono::milliseconds idle_poll{500};    // how often an idle worker looks for work
  // Threads of each job's TD3 updates: a fixed count, or 0 for the cores shared among the jobs
  // running now (at least 1; polled by the job at every episode boundary). Results do not
  // depend on it (learner/kernels.h).
  int threads_per_job = 0;
  // The nice value worker threads (and the update threads they start, which inherit it) run at,
  // so that the HTTP threads answer at once while every core trains: 0 keeps the daemon's own.
  int nice = 10;
  const std::atomic<int>* running = nullptr;  // set by WorkerPool: its busy workers
  size_t keep_checkpoints = 5;  // periodic checkpoints kept per job, besides its best and final
};

// The update threads a job gets under `options` right now.
int UpdateThreads(const WorkerOptions& options);

// Runs one claimed job to its end and records the outcome; `shutdown` asks it to checkpoint and
// requeue. Exceptions from the runner become a failed job (reason internal).
void ExecuteClaim(Store& store, JobRunner& runner, const WorkerOptions& options, const Claim& claim,
                  const std::atomic<bool>& shutdown);

class WorkerPool : public Executor {
 public:
  WorkerPool(Store& store, JobRunner& runner, WorkerOptions options);
  ~WorkerPool() override;
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void Start() override;
  // A job may have become claimable (submitted, retried, released).
  void Wake() override;
  // Stops claiming, asks running jobs to stop (they checkpoint and are requeued), joins.
  void Stop() override;
  int size() const override { return options_.workers; }
  int busy() const override { return busy_; }
  std::string name() const override { return "local"; }

 private:
  void Loop(int index);
  // One pass of worker `owner`: recovers lost leases (at most once a second), then claims and runs
  // one job. True when it ran one (it looks for the next at once).
  bool Pass(const std::string& owner);

  Store& store_;
  JobRunner& runner_;
  WorkerOptions options_;
  std::atomic<int> busy_{0};
  std::atomic<double> last_recovery_{0};
  WakeLoop loop_;
  std::vector<std::thread> threads_;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_WORKERS_H_
