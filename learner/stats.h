// Summary statistics over seeds: the mean and the two-sided 95 % confidence interval of Student's
// t distribution, as the paper's table reports them. The learner's study runner and the server's
// ablation report both use these.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_LEARNER_STATS_H_
#define NEEDLERL_LEARNER_STATS_H_

#include <vector>

namespace needlerl::learner {

// The p-quantile of Student's t with `dof` (> 0, not necessarily whole) degrees of freedom,
// computed exactly (to ~1e-12) by inverting the regularized incomplete beta function; NaN for
// dof <= 0 or p outside (0, 1).
double StudentTQuantile(double p, double dof);

// Two-sided 95 % critical value t_{0.975, dof} (12.706 at 1, 2.776 at 4, 1.984 at 100); NaN for
// dof < 1.
double StudentT975(int dof);

struct MeanCi {
  int n = 0;
  double mean = 0, low = 0, high = 0;  // low == high == mean when n < 2
};

// mean ± t_{0.975, n−1} · s / √n, with s the sample standard deviation (n − 1 in the divisor).
MeanCi MeanWithCi(const std::vector<double>& values);

// The interval of a rate (a share in [0, 1]: success, lift) cut to [0, 1]: with few seeds
// Student's t reaches far outside ("33.3 % [-29.2 %, 95.8 %]"), and no rate can. The one rule for
// every rate's interval the study table, the daemon's report and the dashboard show.
MeanCi ClippedToRate(MeanCi ci);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_STATS_H_
