// The summary of an ablation study, as the paper's table: per variant, the mean and 95 %
// confidence interval (Student's t over seeds) of peak success, final success and mean episode
// length, from the results of the study's succeeded target jobs.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_REPORT_H_
#define NEEDLERL_SERVER_REPORT_H_

#include <vector>

#include <nlohmann/json.hpp>

#include "learner/stats.h"
#include "server/store.h"

namespace needlerl::server {

// The statistics are the learner's (one implementation for the study runner and this report).
using learner::MeanCi;
using learner::MeanWithCi;
using learner::StudentT975;

// {"variants": {name: {"runs", "succeeded", "peak_success": {n, mean, ci95: [lo, hi]}, ...}},
//  "finished", "total", "complete"} over the children of an ablation.
nlohmann::json AblationReport(const std::vector<Job>& children);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_REPORT_H_
