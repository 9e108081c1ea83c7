// The job lifecycle in the daemon's log (log.h), at info: submitted, claimed, checkpoint
// written, finished (or requeued). The Store records the same in its events; these lines are
// written by the Store's callers (the API and the executors), after a transaction has committed,
// so that a job can be followed in journald without opening the database.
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

#include "server/store.h"

namespace needlerl::server {

// A submission that created `root`: its line, then one per child (an ablation's runs).
void LogSubmitted(Store& store, const Job& root);
// An attempt claimed by `owner` (a worker thread, or the Slurm executor).
void LogClaimed(const Claim& claim, std::string_view owner);
// A checkpoint of the claim's attempt, recorded.
void LogCheckpoint(const Claim& claim, int64_t step, std::string_view kind);
// The job's line as it stands now: "job finished" with its state, error reason and duration
// (from its first start) when it has finished, else "job requeued" when it went back to the
// queue. Nothing when the job is gone.
void LogEnded(Store& store, int64_t job_id);

// Store::Finish and Store::Abandon, then LogEnded when they took effect (the fence held).
bool FinishJob(Store& store, const Claim& claim, Ending ending,
               const nlohmann::json& result = nullptr, const std::string& reason = "",
               const std::string& message = "");
Store::Abandoned AbandonJob(Store& store, const Claim& claim, const std::string& why);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_LOG_H_
