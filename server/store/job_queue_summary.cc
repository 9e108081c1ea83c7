// The job queue's aggregate reads for the API (job_queue.h): what an ablation's children add up
// to, and the wall times of finished jobs.
#include <string>
#include <utility>
#include <vector>

#include "server/store/job_queue.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

ChildrenSummary JobQueue::Children(int64_t parent_id) {
  Conn db = Acquire();
  // One pass over the parent's children (jobs_parent index). A child's total is the larger of
  // what it reported and what its spec said at submission; a finished child counts all of it.
  Stmt s(*db,
         "SELECT kind, state, steps_done, max(steps_total, steps_done), started_at, finished_at "
         "FROM jobs WHERE parent_id = ? ORDER BY id");
  s.Bind(1, parent_id);
  ChildrenSummary out;
  while (s.Step()) {
    ChildRun run{s.Text(0), s.Text(1), s.Int(2), s.Int(3), {}, {}};
    if (!s.IsNull(4)) run.started_at = s.Real(4);
    if (!s.IsNull(5)) run.finished_at = s.Real(5);
    const bool final = job_state::IsFinal(run.state);
    ++out.total;
    out.finished += final;
    out.running += run.state == job_state::kRunning;
    out.failed += run.state == job_state::kFailed;
    out.started += run.started_at.has_value();
    out.steps_done += final ? run.steps_total : run.steps_done;
    out.steps_total += run.steps_total;
    out.runs.push_back(std::move(run));
  }
  return out;
}

}  // namespace needlerl::server
