// Job specs as submitted to POST /api/v1/jobs. Each is first checked against its kind's JSON
// Schema (schema/job.<kind>.schema.json, server/jobs/json_schema.h): types, ranges, required and
// unknown fields are the schema's alone. What is checked here is what a schema cannot say: that
// a referenced job or checkpoint exists and is of the right kind, an ablation's variants × seeds,
// and limits on the normalized spec. The learning part (preset, seed, variant, task, config) is
// handed to the runner's Normalize. The result is the normalized spec, every default filled in,
// and the jobs to insert (an ablation expands into its children here). A normalized spec read
// back from GET /api/v1/jobs/{id} conforms to the schema and, posted again, makes the same job.
//
// Thread safety: ValidateSpec is a pure function of its arguments (plus the lookups it is given).
#ifndef NEEDLERL_SERVER_SPEC_H_
#define NEEDLERL_SERVER_SPEC_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/job.h"
#include "server/jobs/json_schema.h"
#include "server/jobs/runner.h"
#include "server/store/store.h"

namespace needlerl::server {

// The limits the server checks beyond the schemas: one across fields (an ablation's size), and
// two on the normalized spec, whose config holds the preset's values besides the overrides the
// schema saw.
struct SpecLimits {
  int max_runs = 64;  // an ablation's variants × seeds
  // Any config field whose name ends in "steps" (the schema's bound: server/jobs/contract.h).
  int64_t max_config_steps = 20000000;
  // config.checkpoint_every: each periodic checkpoint is a file written and fsynced. An
  // operator's floor, above the schema's (tests lower it).
  int64_t min_checkpoint_every = 1000;
};

// Lookups into the store: the kind of an existing job, and the kind of the job that wrote an
// existing checkpoint (nullopt: no such job or checkpoint).
struct SpecContext {
  std::function<std::optional<std::string>(int64_t job_id)> job_kind;
  std::function<std::optional<std::string>(int64_t checkpoint_id)> checkpoint_job_kind;
};

// The jobs to insert, each with its normalized spec and, for a kind that counts steps, the steps
// it will train (steps_total), so that a study's progress counts them from submission.
struct ValidatedSpec {
  NewJob root;
  std::vector<NewJob> children;  // an ablation's optional prior, then its variants × seeds
};

// The spec validated and normalized, or an invalid_spec error naming the field at fault (dotted,
// "" for the whole spec) and what was expected.
Result<ValidatedSpec> ValidateSpec(const nlohmann::json& spec, const JobRunner& runner,
                                   const SpecContext& context, const SpecLimits& limits = {});

// An evaluation's episodes and recorded episodes when its spec names none (as its schema says).
inline constexpr int kDefaultEvalEpisodes = 100;
inline constexpr int kDefaultRecordEpisodes = 3;

// The learning part of a stored (normalized) spec, as learner::RunRequest::spec wants it.
nlohmann::json LearningPart(const nlohmann::json& normalized);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SPEC_H_
