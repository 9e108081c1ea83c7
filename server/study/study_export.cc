// ExportStudy: an ablation in a store as a study directory (see server/study/study_export.h).
#include "server/study/study_export.h"
#include "server/common/data_paths.h"

#include <algorithm>
#include <charconv>
#include <map>
#include <span>

#include "learner/metric_names.h"
#include "server/common/files.h"
#include "server/jobs/report.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

const CurveColumn kRunCurveColumns[8] = {
    {"success_rate", learner::metric::kEvalSuccessRate},
    {"mean_episode_length", learner::metric::kEvalEpisodeLength},
    {"mean_return", learner::metric::kEvalReturn},
    {"lift_rate", learner::metric::kEvalLiftRate},
    {"hold_rate", learner::metric::kEvalHoldRate},
    {"slip_rate", learner::metric::kEvalSlipRate},
    {"val_success_rate", learner::metric::kValSuccessRate},
    {"wall_s", learner::metric::kWallS}};
const CurveColumn kPriorCurveColumns[3] = {
    {"success_rate", learner::metric::kEvalSuccessRate},
    {"val_success_rate", learner::metric::kValSuccessRate},
    {"mean_episode_length", learner::metric::kEvalEpisodeLength}};

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The shortest text that reads back as the same double.
std::string Shortest(double v) {
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, end) : std::to_string(v);
}

// A job's curve: one row per eval/success_rate point, the other columns at the same step.
std::string CurveCsv(Store& store, int64_t job_id, std::span<const CurveColumn> columns) {
  std::vector<std::map<int64_t, double>> series(columns.size());
  for (size_t c = 0; c < columns.size(); ++c) {
    store.results().ScanMetrics(job_id, columns[c].metric, 0, INT64_MAX,
                                [&](int64_t step, double value) { series[c][step] = value; });
  }
  std::string csv = "step";
  for (const CurveColumn& c : columns) csv += std::string(",") + c.column;
  csv += "\n";
  for (const auto& [step, success] : series[0]) {
    csv += std::to_string(step);
    for (const auto& s : series) {
      const auto it = s.find(step);
      csv += "," + (it == s.end() ? std::string() : Shortest(it->second));
    }
    csv += "\n";
  }
  return csv;
}

// The job the ablation's targets learned from: its own prior child, else the job their prior
// reference names (directly or through a checkpoint).
std::optional<int64_t> PriorJobOf(Store& store, const std::vector<Job>& children) {
  for (const Job& c : children) {
    if (c.kind == job_kind::kPrior) return c.id;
  }
  for (const Job& c : children) {
    if (c.kind != job_kind::kTarget || !c.spec.contains("prior")) continue;
    const json& ref = c.spec["prior"];
    if (ref.contains("job") && ref["job"].is_number_integer()) return ref["job"].get<int64_t>();
    if (ref.contains("checkpoint") && ref["checkpoint"].is_number_integer()) {
      if (auto row = store.results().GetCheckpoint(ref["checkpoint"].get<int64_t>()))
        return row->job_id;
    }
  }
  return std::nullopt;
}

// "ours_seed3.csv": the curve file of a run.
std::string CurveFileName(const Job& run) {
  return run.spec.value("variant", std::string("default")) + "_seed" +
         std::to_string(run.spec.value("seed", int64_t{0})) + ".csv";
}

}  // namespace

Status ExportStudy(Store& store, int64_t ablation_id, const fs::path& out) {
  const std::optional<Job> ablation = store.queue().Get(ablation_id);
  if (!ablation) return NotFoundError("job " + std::to_string(ablation_id) + " does not exist");
  if (ablation->kind != job_kind::kAblation) {
    return Status(ErrorCode::kNotAnAblation, "job " + std::to_string(ablation_id) + " is a " +
                                                 ablation->kind + ", not an ablation");
  }
  JobFilter filter;
  filter.parent_id = ablation_id;
  filter.limit = 100000;
  std::vector<Job> children = store.queue().List(filter);
  std::sort(children.begin(), children.end(),
            [](const Job& a, const Job& b) { return a.id < b.id; });
  std::error_code ec;
  fs::create_directories(out / "curves", ec);
  if (ec) return IoError("--out " + out.string() + ": " + ec.message());

  // Each run's curve file and its row of report.json.
  json runs = json::array();
  for (const Job& run : children) {
    if (run.kind != job_kind::kTarget) continue;
    const std::string file = "curves/" + CurveFileName(run);
    if (Status s = WriteFileAtomic(out / file, CurveCsv(store, run.id, kRunCurveColumns));
        !s.ok()) {
      return s.WithMessagePrefix(file + ": ");
    }
    const json prior_checkpoint = run.result.is_object() && run.result.contains("prior_checkpoint")
                                      ? run.result["prior_checkpoint"]
                                      : json(nullptr);
    runs.push_back({{"variant", run.spec.value("variant", "")},
                    {"seed", run.spec.value("seed", int64_t{0})},
                    {"job", run.id},
                    {"state", run.state},
                    {"prior_checkpoint", prior_checkpoint},
                    {"curve_file", file},
                    {"result", run.result}});
  }
  json prior = nullptr;
  if (const std::optional<int64_t> prior_id = PriorJobOf(store, children)) {
    const std::optional<Job> job = store.queue().Get(*prior_id);
    if (job)
      prior = {
          {"job", job->id}, {"state", job->state}, {"spec", job->spec}, {"result", job->result}};
    if (Status s =
            WriteFileAtomic(out / "prior.csv", CurveCsv(store, *prior_id, kPriorCurveColumns));
        !s.ok()) {
      return s.WithMessagePrefix("prior.csv: ");
    }
  }
  const json report = {{"ablation",
                        {{"job", ablation->id},
                         {"name", ablation->name},
                         {"state", ablation->state},
                         {"spec", ablation->spec}}},
                       {"prior", prior},
                       {"report", AblationReport(children)},
                       {"runs", runs}};
  return WriteFileAtomic(out / "report.json", report.dump(2) + "\n")
      .WithMessagePrefix("report.json: ");
}

}  // namespace needlerl::server
