// The queue's policy: claims for executors and study summaries (job_service.h).
#include "server/job_service.h"

#include <unistd.h>
#include <exception>

#include "server/job_log.h"
#include "server/report.h"

namespace needlerl::server {

namespace {

// A summary reads its runs' rows and writes one; this bounds a stall, not the work.
constexpr double kStudyLeaseS = 60;

void Summarize(Store& store, const Claim& study) {
  JobFilter filter;
  filter.parent_id = study.job_id;
  filter.limit = 1000000;
  const nlohmann::json report = AblationReport(store.List(filter));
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

int SummarizeReadyStudies(Store& store) {
  static const std::string owner = kStudyOwnerPrefix + std::to_string(::getpid());
  int summarised = 0;
  while (auto study = store.ClaimNext(owner, kStudyLeaseS, Store::Claimable::kStudies)) {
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
  std::optional<Claim> claim = store.ClaimNext(owner, lease_s, Store::Claimable::kRuns);
  if (claim) LogClaimed(*claim, owner);
  return claim;
}

}  // namespace needlerl::server
