// Summary statistics over seeds: the mean and the two-sided 95 % confidence interval of Student's
// t distribution, as the paper's table reports them. The learner's study runner and the server's
// ablation report both use these.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_LEARNER_STATS_H_
#define NEEDLERL_LEARNER_STATS_H_

#include <vector>

namespace needlerl::learner {

// Two-sided 95 % critical value t_{0.975} of Student's t with `dof` degrees of freedom: exact to
// three decimals for dof 1..30, then 2.000 up to 60 and the normal 1.960 beyond; NaN for dof < 1.
double StudentT975(int dof);

struct MeanCi {
  int n = 0;
  double mean = 0, low = 0, high = 0;  // low == high == mean when n < 2
};

// mean ± t_{0.975, n−1} · s / √n, with s the sample standard deviation (n − 1 in the divisor).
MeanCi MeanWithCi(const std::vector<double>& values);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_STATS_H_
