#include "server/report.h"

#include <map>
#include <string>

namespace needlerl::server {

using nlohmann::json;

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
