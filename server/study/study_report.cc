// RenderStudyReport: the paper's Fig. 4 and a table beside the paper's
// numbers, from a study directory alone (see server/study/study_export.h).
#include <algorithm>
#include <cstdio>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "learner/needle_task.h"
#include "learner/study.h"
#include "learner/variants.h"
#include "server/common/files.h"
#include "server/jobs/job_service.h"
#include "server/study/study_export.h"
#include "server/study/svg_plot.h"

namespace needlerl::server {
namespace {

namespace fs = std::filesystem;
using learner::Curve;
using nlohmann::json;

// A curve file as column name → (step, value) points, empty cells skipped.
std::map<std::string, Curve> ReadCurveCsv(const std::string& text) {
  std::map<std::string, Curve> out;
  std::istringstream in(text);
  std::string line;
  std::vector<std::string> header;
  const auto split = [](const std::string& row) {
    std::vector<std::string> cells(1);
    for (char c : row) {
      if (c == ',') {
        cells.emplace_back();
      } else if (c != '\r') {
        cells.back() += c;
      }
    }
    return cells;
  };
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<std::string> cells = split(line);
    if (header.empty()) {
      header = cells;
      continue;
    }
    if (cells.empty() || cells[0].empty()) continue;
    const int64_t step = std::stoll(cells[0]);
    for (size_t c = 1; c < cells.size() && c < header.size(); ++c) {
      if (!cells[c].empty()) out[header[c]].emplace_back(step, std::stod(cells[c]));
    }
  }
  return out;
}

// Curves of one study: per variant, per column, one curve per seed that succeeded.
using StudyCurves = std::map<std::string, std::map<std::string, std::vector<Curve>>>;

std::string ColorOf(const std::string& variant) {
  const learner::Variant* v = learner::FindVariant(variant);
  return v ? std::string(v->color) : "#7f7f7f";
}

// The variants drawn in one of the paper's figures (learner::kFig*), in table order.
std::vector<std::string> InFigure(unsigned figure) {
  std::vector<std::string> names;
  for (const learner::Variant& v : learner::Variants()) {
    if (v.figures & figure) names.emplace_back(v.name);
  }
  return names;
}

// The across-seed mean of `column` for `variant` with its 95 % band (when there are >= 2 seeds),
// the band clamped to [lo, hi].
PlotSeries MeanSeries(const StudyCurves& curves, const std::string& variant,
                      const std::string& column, double lo, double hi) {
  PlotSeries s;
  s.color = ColorOf(variant);
  const auto v = curves.find(variant);
  if (v == curves.end() || !v->second.count(column)) return s;
  const std::vector<Curve>& seeds = v->second.at(column);
  s.label = variant + " (" + std::to_string(seeds.size()) + " seed" +
            (seeds.size() == 1 ? "" : "s") + ")";
  for (const learner::MeanCurvePoint& p : learner::MeanCurve(seeds)) {
    s.x.push_back(static_cast<double>(p.step));
    s.y.push_back(p.value.mean);
    s.low.push_back(std::clamp(p.value.low, lo, hi));
    s.high.push_back(std::clamp(p.value.high, lo, hi));
  }
  if (seeds.size() < 2) {
    s.low.clear();
    s.high.clear();
  }
  return s;
}

Status WriteFigure(const fs::path& path, const PlotOptions& options,
                   const std::vector<PlotSeries>& series) {
  std::vector<PlotSeries> drawn;
  for (const PlotSeries& s : series) {
    if (!s.x.empty()) drawn.push_back(s);
  }
  return WriteFileAtomic(path, RenderSvgPlot(options, drawn))
      .WithMessagePrefix(path.filename().string() + ": ");
}

Status WriteFigures(const StudyCurves& curves, const std::map<std::string, Curve>& prior,
                    const fs::path& out) {
  const std::vector<std::string> comparison = InFigure(learner::kFigComparison);
  const std::vector<std::string> ablation = InFigure(learner::kFigAblation);
  std::vector<PlotSeries> a, b, c;
  for (const std::string& v : comparison) a.push_back(MeanSeries(curves, v, "success_rate", 0, 1));
  for (const std::string& v : comparison) {
    b.push_back(MeanSeries(curves, v, "mean_episode_length", 0, 1e9));
  }
  for (const std::string& v : ablation) c.push_back(MeanSeries(curves, v, "success_rate", 0, 1));
  const auto plot = [](const char* title, const char* y_label, double y_max) {
    PlotOptions o;
    o.title = title;
    o.x_label = "environment steps";
    o.y_label = y_label;
    o.y_max = y_max;
    return o;
  };
  if (Status e = WriteFigure(
          out / "fig4a_success.svg",
          plot("(a) Success rate on test episodes: mean over seeds, 95 % band", "success rate", 1),
          a);
      !e.ok()) {
    return e;
  }
  if (Status e = WriteFigure(
          out / "fig4b_episode_length.svg",
          plot("(b) Mean episode length: mean over seeds, 95 % band", "episode length (steps)", 0),
          b);
      !e.ok()) {
    return e;
  }
  if (Status e = WriteFigure(
          out / "fig4c_ablation.svg",
          plot("(c) Ablation: success rate, mean over seeds, 95 % band", "success rate", 1), c);
      !e.ok()) {
    return e;
  }
  // (d) The prior: one run, its test curve and (dashed) its validation curve.
  std::vector<PlotSeries> d(2);
  d[0] = {.label = "prior, test", .color = "#d62728"};
  d[1] = {.label = "prior, validation", .color = "#7f7f7f", .dashed = true};
  const char* columns[] = {"success_rate", "val_success_rate"};
  for (int i = 0; i < 2; ++i) {
    const auto it = prior.find(columns[i]);
    if (it == prior.end()) continue;
    for (const auto& [step, value] : it->second) {
      d[i].x.push_back(static_cast<double>(step));
      d[i].y.push_back(value);
    }
  }
  return WriteFigure(out / "fig4d_prior.svg",
                     plot("(d) The prior (NeedleReach): success rate", "success rate", 1), d);
}

std::string Percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100 * v);
  return buf;
}

// "91.1 % [85.0 %, 97.2 %]" (rates, the interval clipped to [0, 1]) or "42.3 [30.1, 54.5]";
// "–" with no seed; one seed has no interval: "98.0 % (1 seed)".
std::string Cell(const learner::MeanCi& ci, bool rate) {
  if (ci.n == 0) return "–";
  char buf[96];
  if (ci.n == 1) {
    if (rate) return Percent(ci.mean) + " (1 seed)";
    std::snprintf(buf, sizeof buf, "%.1f (1 seed)", ci.mean);
    return buf;
  }
  if (rate) {
    std::snprintf(buf, sizeof buf, "%s [%s, %s]", Percent(ci.mean).c_str(),
                  Percent(std::clamp(ci.low, 0.0, 1.0)).c_str(),
                  Percent(std::clamp(ci.high, 0.0, 1.0)).c_str());
  } else {
    std::snprintf(buf, sizeof buf, "%.1f [%.1f, %.1f]", ci.mean, std::max(ci.low, 0.0), ci.high);
  }
  return buf;
}

std::string Steps(int64_t step) { return step < 0 ? "–" : std::to_string(step); }

// "1.23 [0.95, 1.50]": a per-seed measure divided by `by`; "–" without seeds or divisor.
std::string RatioCell(const learner::MeanCi& ci, double by) {
  if (ci.n == 0 || by <= 0) return "–";
  char buf[96];
  if (ci.n == 1) {
    std::snprintf(buf, sizeof buf, "%.2f (1 seed)", ci.mean / by);
  } else {
    std::snprintf(buf, sizeof buf, "%.2f [%.2f, %.2f]", ci.mean / by, std::max(ci.low, 0.0) / by,
                  ci.high / by);
  }
  return buf;
}

// The test episodes of a study's targets, measured again from its spec (the task, grasp,
// threshold, step limit and evaluation count of the ablation's config), or nullopt for a study
// whose task cannot be rebuilt.
std::optional<learner::TestEpisodeReference> TestEpisodesOf(const json& report) {
  const json& ablation = report.value("ablation", json::object());
  const json config = ablation.value("spec", json::object()).value("config", json::object());
  const learner::NeedleTaskOptions options = {
      .pick_and_place = true,
      .success_threshold_m = config.value("success_threshold_m", 0.0),
      .max_steps = static_cast<int>(config.value("max_steps", int64_t{0})),
      .grasp = config.value("grasp", learner::NeedleTaskOptions{}.grasp)};
  const int episodes = static_cast<int>(config.value("eval_episodes", int64_t{50}));
  Result<learner::TestEpisodeReference> r = learner::MeasureTestEpisodes(options, episodes);
  if (!r.ok()) return std::nullopt;
  return *r;
}

std::string PaperCell(const std::string& variant) {
  const learner::Variant* v = learner::FindVariant(variant);
  if (!v || !v->paper_peak) return "–";
  std::string cell = Percent(*v->paper_peak);
  if (!v->paper_note.empty()) cell += " (" + std::string(v->paper_note) + ")";
  return cell;
}

// The study table beside the paper's: every paper variant (marked "not run" when the study has
// none of it), then any other variant the study ran.
std::string TableMarkdown(const json& report,
                          const std::vector<std::pair<std::string, learner::VariantSummary>>& rows,
                          const std::optional<learner::TestEpisodeReference>& test) {
  std::ostringstream md;
  const double minimum = test ? test->kinematic_minimum_steps : 0.0;
  const json& ablation = report.value("ablation", json::object());
  md << "# Study " << ablation.value("name", std::string()) << " (ablation job "
     << ablation.value("job", int64_t{0}) << ") beside the paper\n\n"
     << "Measured on test episodes only (learner/seeds.h): the mean over the seeds that succeeded, "
        "with its Student-t 95 % interval in brackets (rates' intervals clipped to [0, 100 %]). "
        "*Peak of mean* is the highest point of the across-seed mean success curve (what the "
        "paper reports as peak average success rate), at the step given; *mean of seed peaks* "
        "averages each seed's best evaluation. Episode length and the lift, hold and slip rates "
        "are at each seed's last evaluation (lift: the needle point 1 cm above its rest at some "
        "step; hold: still up at the episode's end; slip: back below 1 cm after lifting; "
        "learner/stage2.h); *length ÷ minimum* is the episode length over the mean kinematic "
        "minimum of the same test episodes (below). The paper ran "
     << learner::kPaperSeeds << " seeds of each variant; *seeds* says how many this study ran.\n\n"
     << "| variant | paper: peak average success | peak of mean success | at step | final success "
        "| mean of seed peaks | episode length | length ÷ minimum | steps to 90 % of peak | final "
        "lift rate | final hold rate | final slip rate | preload lift rate | seeds |\n"
     << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  std::vector<std::string> order;
  for (const learner::Variant& v : learner::Variants()) {
    if (v.paper_peak) order.emplace_back(v.name);
  }
  for (const auto& [name, row] : rows) {
    if (std::find(order.begin(), order.end(), name) == order.end()) order.push_back(name);
  }
  for (const std::string& name : order) {
    const auto it =
        std::find_if(rows.begin(), rows.end(), [&](const auto& r) { return r.first == name; });
    md << "| " << name << " | " << PaperCell(name) << " | ";
    if (it == rows.end()) {
      md << "not run | | | | | | | | | | | |\n";
      continue;
    }
    const learner::VariantSummary& s = it->second;
    std::string seeds;
    for (uint64_t seed : s.seeds) seeds += (seeds.empty() ? "" : ", ") + std::to_string(seed);
    md << Cell(s.peak_of_mean_success, true) << " | " << Steps(s.peak_step) << " | "
       << Cell(s.final_success, true) << " | " << Cell(s.mean_of_seed_peak_success, true) << " | "
       << Cell(s.mean_episode_length, false) << " | " << RatioCell(s.mean_episode_length, minimum)
       << " | " << Steps(s.steps_to_90pct_of_peak) << " | " << Cell(s.final_lift_rate, true)
       << " | " << Cell(s.final_hold_rate, true) << " | " << Cell(s.final_slip_rate, true) << " | "
       << Cell(s.preload_lift_rate, true) << " | " << s.succeeded << " of " << s.runs << " ("
       << seeds << ") |\n";
  }
  if (test) {
    const auto fixed = [](double v, int digits) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.*f", digits, v);
      return std::string(buf);
    };
    md << "\nThe " << test->episodes
       << " test episodes, rebuilt from the spec (sim::KinematicMinimumSteps, "
          "learner::MeasureTestEpisodes): kinematic minimum "
       << fixed(test->kinematic_minimum_steps, 2)
       << " steps on average (reach the needle point at 1 cm a step per axis, one step closing "
          "the jaws, carry the needle point to within the threshold at 1 cm a step); the scripted "
          "planner takes "
       << fixed(test->planner_steps, 2) << " steps ("
       << fixed(test->planner_steps / test->kinematic_minimum_steps, 2)
       << " × the minimum) and succeeds in " << fixed(100 * test->planner_success_rate, 1)
       << " % of them.\n";
  }
  return md.str();
}

// The prior and the checkpoint each run used, as a paragraph under the table.
std::string PriorMarkdown(const json& report) {
  std::ostringstream md;
  const json& prior = report.value("prior", json());
  if (prior.is_object()) md << "\nPrior: job " << prior.value("job", int64_t{0}) << ".";
  std::set<std::string> choices;
  for (const json& run : report.value("runs", json::array())) {
    const json& c = run.value("prior_checkpoint", json());
    if (!c.is_object()) continue;
    std::string text = "checkpoint " + c.value("checkpoint", json()).dump() + " (job " +
                       c.value("job", json()).dump() + ", step " + c.value("step", json()).dump() +
                       ")" + ChosenOnWording(c.value("chosen_on", std::string("?")));
    if (c.contains("value") && c["value"].is_number()) text += " " + c["value"].dump();
    choices.insert(text);
  }
  for (const std::string& choice : choices) md << " The runs used " << choice << ".";
  if (!choices.empty() || prior.is_object()) md << "\n";
  return md.str();
}

}  // namespace

Status RenderStudyReport(const fs::path& study, const fs::path& out) {
  const Result<std::string> text = ReadWholeFile(study / "report.json");
  if (!text.ok()) return IoError((study / "report.json").string() + ": cannot be read");
  const json report = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (report.is_discarded() || !report.contains("runs") || !report["runs"].is_array()) {
    return InvalidArgumentError((study / "report.json").string() +
                                ": not a study report (no \"runs\" array)");
  }
  // The runs as the learner's study runs, and their curve files.
  std::vector<learner::StudyRun> runs;
  StudyCurves curves;
  for (const json& run : report["runs"]) {
    learner::StudyRun r;
    r.variant = run.value("variant", std::string());
    r.seed = run.value("seed", uint64_t{0});
    const bool ok = run.value("state", std::string()) == "succeeded";
    r.result.outcome = ok ? learner::RunOutcome::kSucceeded : learner::RunOutcome::kFailed;
    r.result.result = run.value("result", json());
    runs.push_back(r);
    if (!ok) continue;
    const std::string file = run.value("curve_file", std::string());
    const Result<std::string> csv = ReadWholeFile(study / file);
    if (file.empty() || !csv.ok()) return IoError((study / file).string() + ": cannot be read");
    try {
      for (auto& [column, curve] : ReadCurveCsv(*csv)) {
        curves[r.variant][column].push_back(std::move(curve));
      }
    } catch (const std::exception&) {
      return InvalidArgumentError((study / file).string() +
                                  ": not a curve file (a cell is not a number)");
    }
  }
  std::map<std::string, Curve> prior;
  if (const Result<std::string> csv = ReadWholeFile(study / "prior.csv"); csv.ok()) {
    try {
      prior = ReadCurveCsv(*csv);
    } catch (const std::exception&) {
      return InvalidArgumentError((study / "prior.csv").string() +
                                  ": not a curve file (a cell is not a number)");
    }
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) return IoError("--out " + out.string() + ": " + ec.message());
  if (Status e = WriteFigures(curves, prior, out); !e.ok()) return e;
  const std::string md =
      TableMarkdown(report, learner::SummarizeStudy(runs), TestEpisodesOf(report)) +
      PriorMarkdown(report);
  return WriteFileAtomic(out / "table.md", md).WithMessagePrefix("table.md: ");
}

}  // namespace needlerl::server
