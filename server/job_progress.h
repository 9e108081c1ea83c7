// How the API reports a job's state and progress.
//
// A job's own progress is what its worker reported. An ablation's is computed over all its
// children (Store::Children): steps summed over every child's total from submission (a child
// that has not started counts its spec's total as not done, so the fraction never goes back as
// children start), k/N finished, running and failed, and an ETA from the running children's
// rates. Its reported state is "running" from the first child's start until the study itself
// ends, while the stored state machine keeps it "waiting" (for its children) and then "queued"
// and "running" (the summary); the stored state is what the queue and the list filter use.
#ifndef NEEDLERL_SERVER_JOB_PROGRESS_H_
#define NEEDLERL_SERVER_JOB_PROGRESS_H_

#include <string>

#include <nlohmann/json.hpp>

#include "server/store.h"

namespace needlerl::server {

struct JobView {
  std::string state;  // as reported
  // {"steps_done", "steps_total", "fraction" (or null), "eta_s" (or null)}, and for an ablation
  // with children also "children": {"total", "finished", "running", "failed"}.
  nlohmann::json progress;
};

// `children` is the summary of an ablation's children, null for any other job; `now` is Unix
// seconds.
JobView ViewJob(const Job& job, const ChildrenSummary* children, double now);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_PROGRESS_H_
