// RunAttempt (attempt.h): the run's reports batched to its channel, and the waits of a run whose
// storage cannot take writes.
#include <atomic>
#include <exception>
#include <mutex>
#include <utility>

#include "server/common/heartbeat.h"
#include "server/exec/attempt.h"
#include "server/store/db.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// The storage fault `e` is (a DbError of a full or read-only store), or OK.
Status StorageFaultOf(const std::exception& e) {
  const auto* db = dynamic_cast<const DbError*>(&e);
  return db ? db->storage_fault() : Status::Ok();
}

// The run's reports, batched: the heartbeat thread reports progress and metrics (renewing the
// lease and learning of a cancellation); checkpoints report them first.
class Batcher {
 public:
  explicit Batcher(AttemptChannel& channel) : channel_(channel) {}

  void AddMetrics(std::span<const learner::MetricPoint> points) {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& p : points) pending_.push_back({p.name, p.step, p.value});
  }
  void SetProgress(int64_t done, int64_t total) {
    std::lock_guard<std::mutex> lock(mu_);
    done_ = done;
    total_ = total;
    dirty_ = true;
  }
  // One flush at a time (the heartbeat's and a checkpoint's), so that the points a checkpoint's
  // flush finds gone are stored before it returns. A report that fails leaves its points and
  // progress pending for the next (nothing is lost while the store cannot take them); a storage
  // fault is returned, any other failure thrown.
  Status Flush() {
    std::lock_guard<std::mutex> flushing(flush_mu_);
    std::optional<AttemptChannel::Progress> progress;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (dirty_ || !pending_.empty()) {
        progress = AttemptChannel::Progress{done_, total_, {}};
        progress->metrics.swap(pending_);
        dirty_ = false;
      }
    }
    try {
      const AttemptChannel::Answer answer = channel_.Report(progress);
      if (!answer.held) lost_ = true;
      if (answer.cancel) cancel_ = true;
      return Status::Ok();
    } catch (const std::exception& e) {
      Restore(std::move(progress));
      if (Status fault = StorageFaultOf(e); !fault.ok()) return fault;
      throw;
    } catch (...) {
      Restore(std::move(progress));
      throw;
    }
  }
  // One heartbeat; an error (the database busy or full, the daemon unreachable) waits for the
  // next.
  void Beat() {
    try {
      (void)Flush();
    } catch (...) {
    }
  }
  bool lost() const { return lost_; }
  bool cancelled() const { return cancel_; }
  void MarkLost() { lost_ = true; }
  // A checkpoint that could not be stored: the run stops, and fails with the first such error.
  void Fail(Status error) {
    std::lock_guard<std::mutex> lock(mu_);
    if (fault_.ok()) fault_ = std::move(error);
    failed_ = true;
  }
  bool failed() const { return failed_; }
  Status fault() {
    std::lock_guard<std::mutex> lock(mu_);
    return fault_;
  }

 private:
  // Puts a report that was not stored back before what came since.
  void Restore(std::optional<AttemptChannel::Progress> progress) {
    if (!progress) return;
    std::lock_guard<std::mutex> lock(mu_);
    progress->metrics.insert(progress->metrics.end(), pending_.begin(), pending_.end());
    pending_.swap(progress->metrics);
    if (!dirty_) {  // no newer progress came meanwhile
      done_ = progress->done;
      total_ = progress->total;
    }
    dirty_ = true;
  }

  AttemptChannel& channel_;
  std::mutex flush_mu_;  // held across a whole Flush; taken before mu_
  std::mutex mu_;
  std::vector<MetricRow> pending_;  // GUARDED_BY(mu_)
  int64_t done_ = 0, total_ = 0;    // GUARDED_BY(mu_)
  bool dirty_ = false;              // GUARDED_BY(mu_): progress not yet reported
  Status fault_;                    // GUARDED_BY(mu_)
  std::atomic<bool> lost_{false}, cancel_{false}, failed_{false};
};

// `write` (returning a Status; a storage fault it throws is returned as one) until it is done,
// waiting for storage while it fails for want of it; the last error when the wait gives up.
template <typename Write>
Status UntilStored(AttemptChannel& channel, const std::function<bool()>& stop, Write write) {
  for (;;) {
    Status status;
    try {
      status = write();
    } catch (const std::exception& e) {
      status = StorageFaultOf(e);
      if (status.ok()) throw;
    }
    if (!IsStorageFault(status) || !channel.WaitForStorage(status, stop)) return status;
  }
}

learner::RunHooks Hooks(Batcher& batcher, AttemptChannel& channel,
                        const AttemptRunOptions& options) {
  learner::RunHooks hooks;
  hooks.on_metrics = [&batcher](std::span<const learner::MetricPoint> p) { batcher.AddMetrics(p); };
  hooks.on_progress = [&batcher](int64_t done, int64_t total) { batcher.SetProgress(done, total); };
  hooks.on_checkpoint = [&batcher, &channel, &options](int64_t step, std::string_view kind,
                                                       const std::string& bytes) {
    // The metrics up to a checkpoint are stored before it.
    Status stored = UntilStored(channel, options.stop, [&] {
      Status flushed = batcher.Flush();
      return flushed.ok() ? channel.Checkpoint(step, kind, bytes) : flushed;
    });
    if (stored.code() == ErrorCode::kLeaseLost) {
      batcher.MarkLost();
    } else if (!stored.ok() && !IsStorageFault(stored)) {
      batcher.Fail(std::move(stored));
    }
    // A storage fault left here is a stop while waiting: the run stops, not failed.
  };
  hooks.should_stop = [&batcher, &options] {
    return (options.stop && options.stop()) || batcher.cancelled() || batcher.lost() ||
           batcher.failed();
  };
  hooks.update_threads = options.update_threads;
  hooks.on_recorded_episode = [&batcher, &channel, &options](const json& episode) {
    bool held = true;
    const Status stored = UntilStored(channel, options.stop, [&] {
      held = channel.Record(episode);
      return Status::Ok();
    });
    if (!held || !stored.ok()) batcher.MarkLost();
  };
  hooks.on_write_error = [&channel, &options](const Status& error) {
    return IsStorageFault(error) && channel.WaitForStorage(error, options.stop);
  };
  return hooks;
}

}  // namespace

AttemptEnd RunAttempt(JobRunner& runner, const learner::RunRequest& request,
                      AttemptChannel& channel, const AttemptRunOptions& options) {
  Batcher batcher(channel);
  const learner::RunHooks hooks = Hooks(batcher, channel, options);
  AttemptEnd end;
  {
    // Stopped (on the way out of this block) before the last report.
    Heartbeat heartbeat(options.heartbeat, [&] { batcher.Beat(); });
    try {
      end.outcome = OutcomeOf(runner.Run(request, hooks));
    } catch (const std::exception& e) {
      end.outcome = FailedOutcome(InternalError(e.what()));
    }
  }
  if (batcher.failed()) end.outcome = FailedOutcome(batcher.fault());
  // The last report and the end, each once the store takes it. Given up (a stop while the
  // storage is full), the job is left running to the next start, which requeues it.
  if (!batcher.lost() && !UntilStored(channel, options.stop, [&] { return batcher.Flush(); }).ok())
    return end;
  if (batcher.lost()) return end;  // another attempt owns the job now; record nothing
  std::optional<std::string> state;
  if (!UntilStored(channel, options.stop, [&] {
         state = channel.Finish(end.outcome);
         return Status::Ok();
       }).ok()) {
    return end;
  }
  end.state = std::move(state);
  return end;
}

}  // namespace needlerl::server
