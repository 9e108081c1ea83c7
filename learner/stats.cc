#include "learner/stats.h"

#include <algorithm>
#include <cmath>

namespace needlerl::learner {

namespace {

// The continued fraction of the incomplete beta function (modified Lentz), converging for
// x < (a + 1) / (a + b + 2).
double BetaContinuedFraction(double a, double b, double x) {
  constexpr double kTiny = 1e-300, kEpsilon = 1e-16;
  double c = 1, d = 1 - (a + b) * x / (a + 1);
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    // The even step d_{2m}, then the odd step d_{2m+1}.
    for (int odd = 0; odd < 2; ++odd) {
      const double numerator = odd ? -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))
                                   : m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m));
      d = 1 + numerator * d;
      if (std::fabs(d) < kTiny) d = kTiny;
      c = 1 + numerator / c;
      if (std::fabs(c) < kTiny) c = kTiny;
      d = 1 / d;
      h *= d * c;
      if (odd && std::fabs(d * c - 1) < kEpsilon) return h;
    }
  }
  return h;
}

// The regularized incomplete beta function I_x(a, b).
double RegularizedBeta(double a, double b, double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  if (x < (a + 1) / (a + b + 2)) return std::exp(log_front) * BetaContinuedFraction(a, b, x) / a;
  return 1 - std::exp(log_front) * BetaContinuedFraction(b, a, 1 - x) / b;
}

}  // namespace

double StudentTQuantile(double p, double dof) {
  if (!(dof > 0) || !(p > 0 && p < 1)) return NAN;
  if (p == 0.5) return 0;
  // For t > 0, P(T > t) = I_x(dof / 2, 1 / 2) / 2 with x = dof / (dof + t²), which falls as t
  // grows: bisect x in (0, 1) for the upper tail q = min(p, 1 − p), then map back to t.
  const double q = std::min(p, 1 - p);
  double lo = 0, hi = 1;
  for (int i = 0; i < 200 && hi - lo > 1e-300; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (0.5 * RegularizedBeta(0.5 * dof, 0.5, mid) > q) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  const double x = 0.5 * (lo + hi);
  const double t = std::sqrt(dof * (1 - x) / x);
  return p > 0.5 ? t : -t;
}

double StudentT975(int dof) {
  if (dof < 1) return NAN;
  return StudentTQuantile(0.975, dof);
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

MeanCi ClippedToRate(MeanCi ci) {
  ci.low = std::clamp(ci.low, 0.0, 1.0);
  ci.high = std::clamp(ci.high, 0.0, 1.0);
  return ci;
}

}  // namespace needlerl::learner
