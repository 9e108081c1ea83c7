// The summary of an ablation study, as the paper's table: per variant, the mean and 95 %
// confidence interval (Student's t over seeds) of peak success, final success and mean episode
// length, from the results of the study's succeeded target jobs.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_REPORT_H_
#define NEEDLERL_SERVER_REPORT_H_

#include <vector>

#include <nlohmann/json.hpp>

#include "server/store.h"

namespace needlerl::server {

// Two-sided 95 % critical value of Student's t with `dof` degrees of freedom (dof >= 1).
double StudentT975(int dof);

struct MeanCi {
  int n = 0;
  double mean = 0, low = 0, high = 0;  // low == high == mean when n < 2
};
MeanCi MeanWithCi(const std::vector<double>& values);

// {"variants": {name: {"runs", "succeeded", "peak_success": {n, mean, ci95: [lo, hi]}, ...}},
//  "finished", "total", "complete"} over the children of an ablation.
nlohmann::json AblationReport(const std::vector<Job>& children);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_REPORT_H_
