#include "learner/run_spec.h"

#include <algorithm>
#include <array>

#include "learner/kernels.h"
#include "learner/variants.h"

namespace needlerl::learner {
namespace {

constexpr std::array<std::string_view, 3> kStageNames = {"prior", "target", "eval"};

Status Bad(std::string field, std::string message) {
  return InvalidSpecError(std::move(field), std::move(message));
}

// "\"a\", \"b\", \"c\"": a table's names for a message.
std::string Quoted(std::span<const std::string_view> names) {
  std::string out;
  for (std::string_view name : names) {
    out += (out.empty() ? "\"" : ", \"") + std::string(name) + "\"";
  }
  return out;
}

bool OneOf(std::span<const std::string_view> names, const std::string& name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// The spec's stage, preset and seed, into `out`.
Status ParseRun(const nlohmann::json& spec, RunSpec& out) {
  const nlohmann::json stage = spec.value("stage", nlohmann::json());
  const std::string name = stage.is_string() ? stage.get<std::string>() : "";
  const auto row = std::find(kStageNames.begin(), kStageNames.end(), name);
  if (row == kStageNames.end()) {
    return Bad("stage", "must be one of " + Quoted(kStageNames) +
                            (stage.is_string() ? ", got \"" + name + "\"" : std::string()));
  }
  out.stage = static_cast<Stage>(row - kStageNames.begin());

  const nlohmann::json preset = spec.value("preset", nlohmann::json("fast"));
  if (!preset.is_string() || !OneOf(PresetNames(), preset.get<std::string>())) {
    return Bad("preset", "must be one of " + Quoted(PresetNames()) + ", got " + preset.dump());
  }
  out.preset = preset.get<std::string>();

  const nlohmann::json seed = spec.value("seed", nlohmann::json(0));
  if (!seed.is_number_integer() || seed.get<int64_t>() < 0) {
    return Bad("seed", "must be an integer >= 0, got " + seed.dump());
  }
  out.seed = seed.get<uint64_t>();
  return Status::Ok();
}

// A target's variant and the task of `out.stage`, into `out`.
Status ParseTask(const nlohmann::json& spec, RunSpec& out) {
  const bool target = out.stage == Stage::kTarget;
  if (spec.contains("variant")) {
    if (!target) return Bad("variant", "is only allowed with stage \"target\"");
    const nlohmann::json& v = spec["variant"];
    if (!v.is_string() || !FindVariant(v.get<std::string>())) {
      return Bad("variant", "must be one of " + VariantNameList() + "; got " + v.dump());
    }
  }
  if (target) out.variant = spec.value("variant", std::string("ours"));

  const nlohmann::json task =
      spec.value("task", nlohmann::json(target ? "NeedlePickAndPlace" : "NeedleReach"));
  out.task = task.is_string() ? task.get<std::string>() : "";
  const bool task_ok = target ? out.task == "NeedlePickAndPlace"
                              : out.task == "NeedleReach" || out.task == "PointReach2D";
  if (!task_ok) {
    return Bad("task", (target ? std::string("must be \"NeedlePickAndPlace\"")
                               : std::string("must be \"NeedleReach\" (or the test task "
                                             "\"PointReach2D\")")) +
                           ", got " + task.dump());
  }
  return Status::Ok();
}

// Stage-specific checks of the config: what needs a prior, or a scripted planner.
Status CheckStageConfig(const RunSpec& run) {
  const Config& config = run.config;
  if (run.stage != Stage::kTarget && config.preload_source == "prior") {
    return Bad("config.preload_source", "\"prior\" needs a prior: only for stage \"target\"");
  }
  if (run.stage != Stage::kTarget && config.prior_guidance) {
    return Bad("config.prior_guidance", "needs a prior: only for stage \"target\"");
  }
  if (run.task == "PointReach2D" && config.preload_source == "planner") {
    return Bad("config.preload_source", "the task PointReach2D has no scripted planner");
  }
  return Status::Ok();
}

}  // namespace

std::span<const std::string_view> StageNames() { return kStageNames; }

std::string_view StageName(Stage stage) { return kStageNames[static_cast<size_t>(stage)]; }

nlohmann::json RunSpec::ToJson() const {
  nlohmann::json out = {{"stage", StageName(stage)}, {"preset", preset}, {"seed", seed}};
  if (stage == Stage::kTarget) out["variant"] = variant;
  out["task"] = task;
  out["config"] = ConfigToJson(config);
  return out;
}

Result<RunSpec> ParseRunSpec(const nlohmann::json& spec) {
  if (!spec.is_object()) return Bad("", "the spec must be a JSON object");
  for (const auto& [key, value] : spec.items()) {
    if (key != "stage" && key != "preset" && key != "seed" && key != "variant" && key != "config" &&
        key != "task") {
      return Bad(key, "is not a known spec field (stage, preset, seed, variant, task, config)");
    }
  }
  RunSpec out;
  if (Status s = ParseRun(spec, out); !s.ok()) return s;
  if (Status s = ParseTask(spec, out); !s.ok()) return s;
  // Config: the stage's preset, then the variant's fields, then the spec's overrides.
  out.config = *Preset(out.preset, StageName(out.stage));
  if (out.stage == Stage::kTarget) ApplyVariant(out.variant, out.config);
  if (spec.contains("config")) {
    if (Status s = ApplyConfigJson(spec["config"], out.config); !s.ok()) {
      return s.field() == "config" ? s : s.WithFieldPrefix("config.");
    }
  }
  if (Status s = CheckStageConfig(out); !s.ok()) return s;
  // "auto" becomes this CPU's native precision, so that the stored spec says what ran and runs
  // the same elsewhere (bf16 is emulated with the same bits where it is not native).
  if (out.config.precision == "auto") {
    out.config.precision = kernels::PrecisionName(kernels::NativePrecision());
  }
  return out;
}

}  // namespace needlerl::learner
