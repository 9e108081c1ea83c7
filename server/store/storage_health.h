// Whether the data directory takes writes: a full or read-only disk is a state the daemon shows
// and waits out, not a stream of failed writes.
//
// Any write that fails for want of storage (SQLite's "database or disk is full" or read-only
// errors, reported by every connection of the pool; ENOSPC, EROFS, ... from a checkpoint file)
// calls Fault: the store is degraded from then on, with that error. Only a probe clears it: a
// small file written, fsynced and removed in the data directory. Probes run at most once per
// kProbeEvery, from whoever needs to know (an idle worker, an attempt waiting to write, /healthz,
// a submission), so a disk that has space again is noticed within about a second.
//
// Meanwhile: jobs that have not finished show why they wait (Api's job JSON,
// "waiting_for_storage"), /healthz answers 503 and /metrics needlerl_store_degraded 1,
// submissions are answered 507, workers claim nothing, and an attempt that cannot write waits
// (BeginWait) instead of failing. While any attempt waits, the leases that ran out in the
// meantime are not recovered: they ran out because the store could not take the renewals, and
// their attempts go on once it can (EndWait, after a renewal).
//
// Thread safety: thread-safe.
#ifndef NEEDLERL_SERVER_STORAGE_HEALTH_H_
#define NEEDLERL_SERVER_STORAGE_HEALTH_H_

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>

#include "base/status.h"

namespace needlerl::server {

class StorageHealth {
 public:
  static constexpr std::chrono::milliseconds kProbeEvery{500};

  // Probes by writing in `dir` (the data directory); an empty dir (an in-memory store) is never
  // degraded by a probe and always passes one.
  explicit StorageHealth(std::filesystem::path dir);

  // A write failed with `fault` (IsStorageFault): degraded from now on, until a probe passes.
  // The change is logged once, not every failure.
  void Fault(const Status& fault);

  struct Degraded {
    Status fault;  // the first failure since the store was last healthy
    double since;  // its time (Unix seconds)
  };
  // Nothing when writes are taken.
  std::optional<Degraded> degraded() const;

  // While degraded: a probe, when the last was at least kProbeEvery ago; a passing probe clears
  // the fault (logged). True when not degraded afterwards.
  bool Probe();
  // Probes every kProbeEvery until one passes (true) or `stop` returns true (false).
  bool WaitWritable(const std::function<bool()>& stop);

  // An attempt of job `job_id` could not write and waits; EndWait when it has renewed its lease.
  void BeginWait(int64_t job_id);
  void EndWait(int64_t job_id);
  // Attempts waiting now.
  size_t waiting() const;

 private:
  // Writes, fsyncs and removes the probe file; OK, or the error of the step that failed.
  Status WriteProbe() const;

  const std::filesystem::path dir_;
  mutable std::mutex mu_;
  std::condition_variable cleared_;
  std::optional<Degraded> degraded_;                  // GUARDED_BY(mu_)
  std::chrono::steady_clock::time_point last_probe_;  // GUARDED_BY(mu_)
  bool probing_ = false;                              // GUARDED_BY(mu_): one probe at a time
  std::map<int64_t, int> waiting_;                    // GUARDED_BY(mu_): job id -> attempts
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_STORAGE_HEALTH_H_
