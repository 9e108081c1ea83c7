// How the API reports a job's state and progress.
//
// A job's own progress is what its worker reported. An ablation's is computed over all its
// children (JobQueue::Children): steps summed over every child's total from submission (a child
// that has not started counts its spec's total as not done, so the fraction never goes back as
// children start), k/N finished, running and failed, and an ETA from measured rates of the runs
// still to go (StudyEta). Every ETA is rounded to two significant digits: it is an estimate, and
// the event stream sends it only when it changes. Its reported state is "running" from the first
// child's start until the study itself ends, while the stored state machine keeps it "waiting" (for
// its children) and then "queued" and "running" (the summary); the stored state is what the queue
// and the list filter use.
#ifndef NEEDLERL_SERVER_JOB_PROGRESS_H_
#define NEEDLERL_SERVER_JOB_PROGRESS_H_

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/store/store.h"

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

// Seconds until a study's unfinished runs are done: each run's steps to go at the seconds per
// step measured on the study's runs of its kind (the succeeded runs' whole durations when there
// are any: a run's first minutes, its preload, run faster than the rest; else the running runs'
// time so far), or of any kind when its own has no measure yet, shared among the runs running
// now (at least one). Nothing when no run has a measure yet.
std::optional<double> StudyEta(const std::vector<ChildRun>& runs, double now);

// `seconds` to two significant digits (4321 -> 4300, 47.4 -> 47).
double RoundEta(double seconds);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_JOB_PROGRESS_H_
