// The policy above the store: checkpoint choice, claims for executors, study summaries
// (job_service.h).
#include "server/jobs/job_service.h"

#include <unistd.h>
#include <exception>

#include "learner/metric_names.h"
#include "server/jobs/report.h"
#include "server/store/job_log.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

using nlohmann::json;

namespace {

// The chosen_on of a checkpoint a spec named by its id.
constexpr char kNamedById[] = "named by id";

// A summary reads its runs' rows and writes one; this bounds a stall, not the work.
constexpr double kStudyLeaseS = 60;

void Summarize(Store& store, const Claim& study) {
  JobFilter filter;
  filter.parent_id = study.job_id;
  filter.limit = 1000000;
  const nlohmann::json report = AblationReport(store.queue().List(filter));
  int succeeded = 0;
  for (const auto& [name, row] : report["variants"].items()) {
    succeeded += row["succeeded"].get<int>();
  }
  if (succeeded == 0) {
    FinishJob(store, study, Ending::kFailed, report, "internal", "no run of the study succeeded");
  } else {
    FinishJob(store, study, Ending::kSucceeded, report);
  }
}

}  // namespace

json CheckpointChoiceJson(const CheckpointChoice& choice) {
  return {{"checkpoint", choice.row.id},
          {"job", choice.row.job_id},
          {"step", choice.row.step},
          {"kind", choice.row.kind},
          {"chosen_on", choice.chosen_on},
          {"value", choice.value ? json(*choice.value) : json(nullptr)}};
}

std::string CheckpointChoiceLabel(const CheckpointChoice& choice) {
  std::ostringstream label;
  label << CheckpointLabel(choice.row) << ChosenOnWording(choice.chosen_on);
  if (choice.value) label << ' ' << json(*choice.value).dump();
  return label.str();
}

std::string ChosenOnWording(const std::string& chosen_on) {
  if (chosen_on == kNamedById) return ", " + chosen_on;
  return ", chosen on " + chosen_on;
}

std::optional<CheckpointChoice> BestCheckpoint(ResultStore& results, int64_t job_id) {
  if (auto peak = results.CheckpointAtPeak(job_id, learner::metric::kValSuccessRate)) {
    return CheckpointChoice{peak->first, "validation success_rate", peak->second};
  }
  auto final_row = results.LatestCheckpoint(job_id, true);
  if (!final_row) return std::nullopt;
  return CheckpointChoice{*final_row, "final (no validation evaluation at a checkpoint)", {}};
}

std::optional<CheckpointChoice> ReferencedCheckpoint(ResultStore& results, const json& ref) {
  if (ref.contains("job") && ref["job"].is_number_integer()) {
    return BestCheckpoint(results, ref["job"].get<int64_t>());
  }
  if (ref.contains("checkpoint") && ref["checkpoint"].is_number_integer()) {
    auto row = results.GetCheckpoint(ref["checkpoint"].get<int64_t>());
    if (!row) return std::nullopt;
    return CheckpointChoice{*row, kNamedById, {}};
  }
  return std::nullopt;
}

std::vector<std::string> PruneCheckpoints(ResultStore& results, int64_t job_id, size_t keep) {
  const std::optional<CheckpointChoice> best = BestCheckpoint(results, job_id);
  return results.PruneCheckpoints(job_id, keep, best ? best->row.id : int64_t{0});
}

int SummarizeReadyStudies(Store& store) {
  static const std::string owner = kStudyOwnerPrefix + std::to_string(::getpid());
  // Every idle worker's poll comes here: a read finds most of them with no study ready, without
  // taking the database's write lock as a claim does.
  JobFilter ready;
  ready.state = std::string(job_state::kQueued);
  ready.kind = std::string(job_kind::kAblation);
  ready.limit = 1;
  if (store.queue().List(ready).empty()) return 0;
  int summarised = 0;
  while (auto study = store.queue().ClaimNext(owner, kStudyLeaseS, JobQueue::Claimable::kStudies)) {
    LogClaimed(*study, owner);
    try {
      Summarize(store, *study);
    } catch (const std::exception& e) {
      FinishJob(store, *study, Ending::kFailed, nullptr, "internal", e.what());
    }
    ++summarised;
  }
  return summarised;
}

std::optional<Claim> ClaimRunnable(Store& store, const std::string& owner, double lease_s) {
  SummarizeReadyStudies(store);
  std::optional<Claim> claim = store.queue().ClaimNext(owner, lease_s, JobQueue::Claimable::kRuns);
  if (claim) LogClaimed(*claim, owner);
  return claim;
}

}  // namespace needlerl::server
