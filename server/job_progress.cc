#include "server/job_progress.h"

#include <algorithm>

#include "server/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

json Progress(int64_t done, int64_t total) {
  json out = {
      {"steps_done", done}, {"steps_total", total}, {"fraction", nullptr}, {"eta_s", nullptr}};
  if (total > 0) {
    out["fraction"] = std::min(1.0, static_cast<double>(done) / static_cast<double>(total));
  }
  return out;
}

// A job's own progress: the ETA extrapolates its elapsed time since it started.
JobView OwnView(const Job& job, double now) {
  JobView view{job.state, Progress(job.steps_done, job.steps_total)};
  const json& fraction = view.progress["fraction"];
  if (job.state == job_state::kRunning && job.started_at && fraction.is_number() && fraction > 0) {
    const double f = fraction.get<double>();
    view.progress["eta_s"] = (now - *job.started_at) / f * (1.0 - f);
  }
  return view;
}

}  // namespace

JobView ViewJob(const Job& job, const ChildrenSummary* children, double now) {
  if (!children || children->total == 0) return OwnView(job, now);
  const ChildrenSummary& c = *children;
  JobView view{job.state, Progress(c.steps_done, c.steps_total)};
  // Waiting for its children (or queued for its summary after them), the study runs as soon as
  // one of them has started.
  if ((job.state == job_state::kWaiting || job.state == job_state::kQueued) && c.started > 0) {
    view.state = job_state::kRunning;
  }
  if (view.state == job_state::kRunning) {
    const int64_t left = std::max<int64_t>(0, c.steps_total - c.steps_done);
    if (left == 0) {
      view.progress["eta_s"] = 0.0;
    } else if (c.steps_per_s > 0) {
      view.progress["eta_s"] = static_cast<double>(left) / c.steps_per_s;
    }
  }
  view.progress["children"] = {
      {"total", c.total}, {"finished", c.finished}, {"running", c.running}, {"failed", c.failed}};
  return view;
}

}  // namespace needlerl::server
