#include "server/exec/workers.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <thread>
#include <utility>

#include "server/common/log.h"
#include "server/jobs/job_service.h"
#include "server/store/db.h"

namespace needlerl::server {

int UpdateThreads(const WorkerOptions& options) {
  if (options.threads_per_job > 0) return options.threads_per_job;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int running = options.running ? std::max(options.running->load(), 1) : 1;
  return std::max(1, cores / running);
}

WorkerPool::WorkerPool(Store& store, JobRunner& runner, WorkerOptions options)
    : store_(store), runner_(runner), options_(std::move(options)) {
  options_.running = &busy_;
}

WorkerPool::~WorkerPool() { Stop(); }

void WorkerPool::Start() {
  for (int i = 0; i < options_.workers; ++i) threads_.emplace_back([this, i] { Loop(i); });
}

void WorkerPool::Wake() { loop_.Wake(); }

void WorkerPool::Stop() {
  loop_.RequestStop();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

void WorkerPool::Loop(int index) {
  // Linux keeps a nice value per thread: this one and the threads it starts train below the
  // HTTP threads (at the daemon's own nice when that is already lower).
  if (options_.nice > 0) {
    const int tid = static_cast<int>(::gettid());
    errno = 0;
    const int current = ::getpriority(PRIO_PROCESS, tid);
    if (errno == 0 && current < options_.nice) ::setpriority(PRIO_PROCESS, tid, options_.nice);
  }
  const std::string owner = options_.owner_prefix + std::to_string(index);
  loop_.Run(options_.idle_poll, [&] { return Pass(owner); });
}

bool WorkerPool::Pass(const std::string& owner) {
  // While the data directory cannot take writes nothing is claimed (a claim is a write); an
  // idle worker probes it instead (storage_health.h).
  StorageHealth& health = store_.health();
  if (!health.Probe()) return false;
  try {
    // Leases that were not renewed in time belong to lost workers (another process, or a
    // hung run); any idle worker puts them back, at most once a second. Not while an attempt
    // waits for storage: its lease ran out because the store could not take the renewal.
    double now = NowSeconds();
    if (health.waiting() == 0 && now - last_recovery_.load() > 1.0) {
      last_recovery_ = now;
      if (int lost = store_.queue().RecoverLeases(now); lost > 0) {
        log::Warn("requeued or failed job(s) whose lease ran out", {{"jobs", lost}});
      }
    }
    if (auto claim = ClaimRunnable(store_, owner, options_.lease_s)) {
      ++busy_;
      struct BusyGuard {
        std::atomic<int>& n;
        ~BusyGuard() { --n; }
      } guard{busy_};
      ExecuteClaim(store_, runner_, options_, *claim, loop_.stopping());
      return true;
    }
  } catch (const DbError& e) {
    // A storage fault is the health's to report (once, not on every pass).
    if (e.storage_fault().ok())
      log::Error("worker error", {{"worker", owner}, {"error", e.what()}});
  } catch (const std::exception& e) {
    log::Error("worker error", {{"worker", owner}, {"error", e.what()}});
  }
  return false;
}

}  // namespace needlerl::server
