// The policy above the store's mechanics (the job queue and the results store, store.h): which
// claims executors get, the summary of a study, and which checkpoint a reference names (and so
// which a pruning spares).
//
// An ablation is a study, not a run: it waits for its children, and once they have all ended
// the queue itself writes its report (AblationReport) and finishes it — succeeded when any run
// succeeded, failed otherwise. No executor ever holds one: ClaimRunnable summarises every study
// that is ready, then claims a run. A summary holds its job under an owner starting with
// kStudyOwnerPrefix for the moment it takes, so a daemon that died in one requeues it at its
// next start (RecoverAfterRestart), and any worker recovers it once its lease runs out.
//
// A prior reference {"job": id} names the checkpoint taken where that job's val/success_rate
// (validation episodes, never the test ones: learner/seeds.h) was highest, the latest among
// equals, else its final (or newest) one: a run's last checkpoint is not always its best (a fast
// prior evaluated 1.0 at 160k steps and 0.32 at its final 200k). {"checkpoint": id} names that
// one.
//
// Thread safety: as the Store's (any thread); two callers never summarise the same study.
#ifndef NEEDLERL_SERVER_JOB_SERVICE_H_
#define NEEDLERL_SERVER_JOB_SERVICE_H_

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/store/store.h"

namespace needlerl::server {

// Which checkpoint a reference chose, and on what (learner/seeds.h: only validation episodes may
// choose anything).
struct CheckpointChoice {
  CheckpointRow row;
  // "validation success_rate" (the best val/success_rate at a checkpoint's step), "named by id"
  // ({"checkpoint": id}), or "final (no validation evaluation at a checkpoint)".
  std::string chosen_on;
  std::optional<double> value;  // val/success_rate at row.step, when chosen on it
};
// {"checkpoint", "job", "step", "kind", "chosen_on", "value" (or null)}, as a target's result
// records its prior.
nlohmann::json CheckpointChoiceJson(const CheckpointChoice& choice);
// CheckpointLabel plus what chose it: "checkpoint 8 (...), chosen on validation success_rate 0.96",
// or "checkpoint 8 (...), named by id".
std::string CheckpointChoiceLabel(const CheckpointChoice& choice);
// How a choice reads after its checkpoint: ", chosen on <chosen_on>" for a choice by a measure
// (or the final one), ", named by id" for one the spec named (chosen_on "named by id").
std::string ChosenOnWording(const std::string& chosen_on);

// The checkpoint a {"job": id} reference names (see above).
std::optional<CheckpointChoice> BestCheckpoint(ResultStore& results, int64_t job_id);
// The checkpoint a spec reference names: {"job": id} its BestCheckpoint, {"checkpoint": id}
// that one; nothing when the reference names neither or the checkpoint is missing.
std::optional<CheckpointChoice> ReferencedCheckpoint(ResultStore& results,
                                                     const nlohmann::json& ref);
// Deletes a job's periodic checkpoints beyond its newest `keep`, sparing its BestCheckpoint
// (and any a spec names); returns their files for the caller to remove.
std::vector<std::string> PruneCheckpoints(ResultStore& results, int64_t job_id, size_t keep);

inline constexpr char kStudyOwnerPrefix[] = "study:";

// Summarises the studies whose runs have all ended; returns how many.
int SummarizeReadyStudies(Store& store);

// SummarizeReadyStudies, then the queued run (any kind but ablation) of highest priority,
// claimed for `owner` and logged (LogClaimed), or nothing.
std::optional<Claim> ClaimRunnable(Store& store, const std::string& owner, double lease_s);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_SERVICE_H_
