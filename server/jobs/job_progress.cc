#include "server/jobs/job_progress.h"

#include <algorithm>
#include <cmath>

#include "server/store/job_vocab.h"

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
    view.progress["eta_s"] = RoundEta((now - *job.started_at) / f * (1.0 - f));
  }
  return view;
}

// Seconds per step measured on `runs` of `kind` (any kind when empty): the succeeded ones' whole
// durations over their steps, else the running ones' time so far over their steps done; nothing
// without a measure.
std::optional<double> SecondsPerStep(const std::vector<ChildRun>& runs, const std::string& kind,
                                     double now) {
  double finished_s = 0, running_s = 0;
  int64_t finished_steps = 0, running_steps = 0;
  for (const ChildRun& r : runs) {
    if ((!kind.empty() && r.kind != kind) || !r.started_at) continue;
    if (r.state == job_state::kSucceeded && r.finished_at && r.steps_total > 0) {
      finished_s += *r.finished_at - *r.started_at;
      finished_steps += r.steps_total;
    } else if (r.state == job_state::kRunning && r.steps_done > 0 && now > *r.started_at) {
      running_s += now - *r.started_at;
      running_steps += r.steps_done;
    }
  }
  if (finished_steps > 0) return finished_s / static_cast<double>(finished_steps);
  if (running_steps > 0) return running_s / static_cast<double>(running_steps);
  return std::nullopt;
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
    } else if (std::optional<double> eta = StudyEta(c.runs, now)) {
      view.progress["eta_s"] = RoundEta(*eta);
    }
  }
  view.progress["children"] = {
      {"total", c.total}, {"finished", c.finished}, {"running", c.running}, {"failed", c.failed}};
  return view;
}

std::optional<double> StudyEta(const std::vector<ChildRun>& runs, double now) {
  double work_s = 0;  // of one run slot
  int64_t running = 0;
  for (const ChildRun& r : runs) {
    if (job_state::IsFinal(r.state)) continue;
    running += r.state == job_state::kRunning;
    const int64_t left = std::max<int64_t>(0, r.steps_total - r.steps_done);
    if (left == 0) continue;
    std::optional<double> per_step = SecondsPerStep(runs, r.kind, now);
    if (!per_step) per_step = SecondsPerStep(runs, "", now);
    if (!per_step) return std::nullopt;
    work_s += static_cast<double>(left) * *per_step;
  }
  return work_s / static_cast<double>(std::max<int64_t>(1, running));
}

double RoundEta(double seconds) {
  if (!(seconds > 0)) return 0;
  const double unit = std::pow(10.0, std::floor(std::log10(seconds)) - 1);
  return std::round(seconds / unit) * unit;
}

}  // namespace needlerl::server
