// Job specs as submitted to POST /api/v1/jobs: the server's part (kind, name, priority,
// dependencies, the prior a target starts from, an ablation's variants × seeds, an evaluation's
// checkpoint) is checked here; the learning part (preset, seed, variant, config) is handed to the
// runner's Normalize. The result is the normalized spec, every default filled in, and the jobs
// to insert (an ablation expands into its children here).
//
// The JSON Schemas in schema/job.*.schema.json describe the same rules; a test feeds both the
// same good and bad specs.
//
// Thread safety: ValidateSpec is a pure function of its arguments (plus the lookups it is given).
#ifndef NEEDLERL_SERVER_SPEC_H_
#define NEEDLERL_SERVER_SPEC_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "learner/job.h"
#include "server/runner.h"
#include "server/store.h"

namespace needlerl::server {

// Limits checked before a job is queued, so that no spec can exhaust memory or disk.
struct SpecLimits {
  int max_name_chars = 200;
  int max_depends_on = 64;
  int max_runs = 64;  // an ablation's variants × seeds
  int max_seeds = 32;
  int max_eval_episodes = 10000;
  int max_record_episodes = 20;
  int max_priority = 1000;  // |priority|
  int max_attempts = 10;
  int64_t max_config_steps = 20'000'000;  // any config field whose name ends in "steps"
  // config.checkpoint_every: each periodic checkpoint is a file written and fsynced.
  int64_t min_checkpoint_every = 1000;
};

// Lookups into the store: the kind of an existing job, whether a checkpoint exists.
struct SpecContext {
  std::function<std::optional<std::string>(int64_t job_id)> job_kind;
  std::function<bool(int64_t checkpoint_id)> checkpoint_exists;
};

struct ValidatedSpec {
  NewJob root;
  std::vector<NewJob> children;  // an ablation's optional prior, then its variants × seeds
};

using SpecError = learner::SpecError;

std::variant<ValidatedSpec, SpecError> ValidateSpec(const nlohmann::json& spec,
                                                    const JobRunner& runner,
                                                    const SpecContext& context,
                                                    const SpecLimits& limits = {});

// The learning part of a stored (normalized) spec, as learner::RunRequest::spec wants it.
nlohmann::json LearningPart(const nlohmann::json& normalized);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SPEC_H_
