// The summary of an ablation study, as the paper's table: the learner's StudyTable
// (learner/study.h: per variant the peak of the across-seed mean success curve with its 95 %
// CI, final success, mean of per-seed peaks, episode length, steps to 90 % of peak, lift rates)
// over the results of the study's succeeded target jobs.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_REPORT_H_
#define NEEDLERL_SERVER_REPORT_H_

#include <vector>

#include <nlohmann/json.hpp>

#include "learner/stats.h"
#include "server/store/store.h"

namespace needlerl::server {

// The statistics are the learner's (one implementation for the study runner and this report).
using learner::MeanCi;
using learner::MeanWithCi;
using learner::StudentT975;

// StudyTable's {"variants": {...}, "definitions": {...}} plus "finished", "total" and
// "complete" over the target children of an ablation.
nlohmann::json AblationReport(const std::vector<Job>& children);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_REPORT_H_
