#include "server/jobs/report.h"
#include "server/store/job_vocab.h"

#include <algorithm>
#include <string>

#include "learner/study.h"

namespace needlerl::server {

using nlohmann::json;

json AblationReport(const std::vector<Job>& children) {
  // The target children as the learner's study runs (in id order, whatever order they came in),
  // so that the table is the learner's StudyTable.
  std::vector<const Job*> targets;
  for (const Job& child : children) {
    if (child.kind == job_kind::kTarget) targets.push_back(&child);
  }
  std::sort(targets.begin(), targets.end(),
            [](const Job* a, const Job* b) { return a->id < b->id; });
  std::vector<learner::StudyRun> runs;
  int finished = 0;
  for (const Job* child : targets) {
    if (job_state::IsFinal(child->state)) ++finished;
    learner::StudyRun run;
    run.variant = child->spec.value("variant", "");
    run.seed = child->spec.value("seed", uint64_t{0});
    const bool ok = child->state == job_state::kSucceeded && child->result.is_object();
    run.result.outcome = ok ? learner::RunOutcome::kSucceeded : learner::RunOutcome::kFailed;
    if (ok) run.result.result = child->result;
    runs.push_back(std::move(run));
  }
  json out = learner::StudyTable(learner::SummarizeStudy(runs));
  const int total = static_cast<int>(targets.size());
  out["finished"] = finished;
  out["total"] = total;
  out["complete"] = finished == total;
  return out;
}

}  // namespace needlerl::server
