#include "learner/stats.h"

#include <cmath>

namespace needlerl::learner {

double StudentT975(int dof) {
  // t_{0.975, dof} for dof = 1..30; beyond that the normal value is within 2 %.
  static constexpr double kTable[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306,
                                      2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
                                      2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
                                      2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  if (dof < 1) return NAN;
  if (dof <= 30) return kTable[dof - 1];
  return dof <= 60 ? 2.000 : 1.960;
}

MeanCi MeanWithCi(const std::vector<double>& values) {
  MeanCi out;
  out.n = static_cast<int>(values.size());
  if (out.n == 0) return out;
  double sum = 0;
  for (double v : values) sum += v;
  out.mean = sum / out.n;
  out.low = out.high = out.mean;
  if (out.n < 2) return out;
  double squares = 0;
  for (double v : values) squares += (v - out.mean) * (v - out.mean);
  // Half-width t · s / √n, with the sample standard deviation s.
  const double half = StudentT975(out.n - 1) * std::sqrt(squares / (out.n - 1)) / std::sqrt(out.n);
  out.low = out.mean - half;
  out.high = out.mean + half;
  return out;
}

}  // namespace needlerl::learner
