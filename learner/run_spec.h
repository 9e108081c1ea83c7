// A learning run's spec parsed once into types: its stage, preset, seed, variant, task and whole
// Config. RunJob, MakeTrainer and LoadPrior parse the JSON they are handed here and pass only
// a RunSpec below; NormalizeSpec (learner/job.h) is ParseRunSpec then ToJson.
//
// Thread safety: plain values and pure functions.
#ifndef NEEDLERL_LEARNER_RUN_SPEC_H_
#define NEEDLERL_LEARNER_RUN_SPEC_H_

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/config.h"

namespace needlerl::learner {

// A learning stage: a NeedleReach prior (stage 1), a NeedlePickAndPlace target learning from a
// prior (stage 2), or the evaluation of a checkpoint.
enum class Stage { kPrior, kTarget, kEval };

// The stages' names in enum order: "prior", "target", "eval".
std::span<const std::string_view> StageNames();
// The name of `stage` (a row of StageNames()).
std::string_view StageName(Stage stage);

struct RunSpec {
  Stage stage = Stage::kPrior;
  std::string preset = "fast";  // a row of PresetNames()
  uint64_t seed = 0;
  std::string variant;  // a target's (learner/variants.h); empty for the other stages
  std::string task;     // NeedleReach or PointReach2D (prior, eval); NeedlePickAndPlace (target)
  Config config;        // the stage's preset, then the variant, then the spec's overrides

  // The goal channel the stage learns: 1 (g2) for a target, else 0.
  int channel() const { return stage == Stage::kTarget ? 1 : 0; }
  // The normalized spec: {"stage", "preset", "seed", "variant" (a target's), "task", "config"
  // (every field)}, what NormalizeSpec returns and a checkpoint records.
  nlohmann::json ToJson() const;
};

// Parses and checks the learning part of a job spec (its fields and defaults: NormalizeSpec,
// learner/job.h). Config's "auto" precision becomes this CPU's native one. An invalid_spec error
// names the field at fault and what was expected.
Result<RunSpec> ParseRunSpec(const nlohmann::json& spec);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_RUN_SPEC_H_
