// The job queue's aggregate reads for the API (job_queue.h): what an ablation's children add up
// to, and the wall times of finished jobs.
#include <string>
#include <utility>
#include <vector>

#include "server/job_queue.h"

namespace needlerl::server {

ChildrenSummary JobQueue::Children(int64_t parent_id, double now) {
  Conn db = Acquire();
  // One pass over the parent's children (jobs_parent index). A child's total is the larger of
  // what it reported and what its spec said at submission; a finished child counts all of it.
  Stmt s(*db,
         "SELECT count(*), "
         "coalesce(sum(state IN ('succeeded', 'failed', 'cancelled')), 0), "
         "coalesce(sum(state = 'running'), 0), "
         "coalesce(sum(state = 'failed'), 0), "
         "coalesce(sum(started_at IS NOT NULL), 0), "
         "coalesce(sum(CASE WHEN state IN ('succeeded', 'failed', 'cancelled') "
         "  THEN max(steps_total, steps_done) ELSE steps_done END), 0), "
         "coalesce(sum(max(steps_total, steps_done)), 0), "
         "coalesce(sum(CASE WHEN state = 'running' AND started_at < ?2 "
         "  THEN steps_done / (?2 - started_at) ELSE 0 END), 0.0) "
         "FROM jobs WHERE parent_id = ?1");
  s.Bind(1, parent_id).Bind(2, now);
  ChildrenSummary out;
  if (!s.Step()) return out;
  out.total = s.Int(0);
  out.finished = s.Int(1);
  out.running = s.Int(2);
  out.failed = s.Int(3);
  out.started = s.Int(4);
  out.steps_done = s.Int(5);
  out.steps_total = s.Int(6);
  out.steps_per_s = s.Real(7);
  return out;
}

}  // namespace needlerl::server
