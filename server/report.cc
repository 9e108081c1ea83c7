#include "server/report.h"

#include <cmath>
#include <map>
#include <string>

namespace needlerl::server {

using nlohmann::json;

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
  // Half-width t · s / sqrt(n), with the sample standard deviation s.
  double half = StudentT975(out.n - 1) * std::sqrt(squares / (out.n - 1)) / std::sqrt(out.n);
  out.low = out.mean - half;
  out.high = out.mean + half;
  return out;
}

json AblationReport(const std::vector<Job>& children) {
  static const char* kMeasures[] = {"peak_success", "final_success", "mean_episode_length"};
  struct PerVariant {
    int runs = 0, succeeded = 0;
    std::map<std::string, std::vector<double>> values;
    std::vector<int64_t> seeds;
  };
  std::map<std::string, PerVariant> variants;
  int finished = 0, total = 0;
  for (const Job& child : children) {
    if (child.kind != "target") continue;
    ++total;
    PerVariant& pv = variants[child.spec.value("variant", "")];
    ++pv.runs;
    if (child.state == "succeeded" || child.state == "failed" || child.state == "cancelled") {
      ++finished;
    }
    if (child.state != "succeeded" || !child.result.is_object()) continue;
    ++pv.succeeded;
    pv.seeds.push_back(child.spec.value("seed", int64_t{0}));
    for (const char* m : kMeasures) {
      if (child.result.contains(m) && child.result[m].is_number()) {
        pv.values[m].push_back(child.result[m].get<double>());
      }
    }
  }
  json out = {{"variants", json::object()},
              {"finished", finished},
              {"total", total},
              {"complete", finished == total}};
  for (auto& [name, pv] : variants) {
    json row = {{"runs", pv.runs}, {"succeeded", pv.succeeded}, {"seeds", pv.seeds}};
    for (const char* m : kMeasures) {
      MeanCi ci = MeanWithCi(pv.values[m]);
      row[m] = {{"n", ci.n}, {"mean", ci.mean}, {"ci95", {ci.low, ci.high}}};
    }
    out["variants"][name] = row;
  }
  return out;
}

}  // namespace needlerl::server
