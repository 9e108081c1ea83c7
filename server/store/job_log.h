// The job lifecycle in the daemon's log (log.h), at info: submitted, claimed, checkpoint
// written, finished (or requeued). The Store records the same in its events; these lines are
// written after a transaction has committed, so that a job can be followed in journald without
// opening the database. "job finished" is written by the Store itself, once for every job that
// reaches a final state, whatever ended it (job_queue.h's SetEndedListener); the others by the
// Store's callers (the API and the executors).
//
//   job submitted id=3 kind=prior parent=null
//   job claimed id=3 kind=prior attempt=1 owner=local:4242:0
//   job checkpoint id=3 attempt=1 step=50 kind=latest
//   job finished id=3 state=succeeded reason=null duration_s=12.5 attempts=1
//
// Thread safety: as the Store's (any thread).
#ifndef NEEDLERL_SERVER_JOB_LOG_H_
#define NEEDLERL_SERVER_JOB_LOG_H_

#include <cstdint>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "server/store/store.h"

namespace needlerl::server {

// A submission that created `root`: its line, then one per child (an ablation's runs).
void LogSubmitted(Store& store, const Job& root);
// An attempt claimed by `owner` (a worker thread, or the Slurm executor).
void LogClaimed(const Claim& claim, std::string_view owner);
// A checkpoint of the claim's attempt, recorded.
void LogCheckpoint(const Claim& claim, int64_t step, std::string_view kind);
// "job finished" with the job's state, error reason and duration (from its first start); a
// failed job's at warn. The Store calls it (above); nothing when the job is gone or unfinished.
void LogFinished(Store& store, int64_t job_id);
// "job requeued" when the job went back to the queue (an attempt that did not end it: a
// shutdown, an interruption, a lost worker with attempts left); nothing otherwise (a job that
// ended was logged by the Store).
void LogIfRequeued(Store& store, int64_t job_id);

// JobQueue::Finish and JobQueue::Abandon, then LogIfRequeued when they took effect (the fence
// held).
bool FinishJob(Store& store, const Claim& claim, Ending ending,
               const nlohmann::json& result = nullptr, const std::string& reason = "",
               const std::string& message = "");
JobQueue::Abandoned AbandonJob(Store& store, const Claim& claim, const std::string& why);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_LOG_H_
