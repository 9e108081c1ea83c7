// The seam between the daemon and whatever trains: validating the learning part of a spec and
// running one job through learner::RunHooks. The local implementation calls the learner in
// process (learner_runner.cc); tests use a double; a remote executor can be another one.
//
// Thread safety: implementations must allow Run() on several threads at once (one job each).
#ifndef NEEDLERL_SERVER_RUNNER_H_
#define NEEDLERL_SERVER_RUNNER_H_

#include <cstdint>
#include <memory>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/cost_model.h"
#include "learner/job.h"

namespace needlerl::server {

class JobRunner {
 public:
  virtual ~JobRunner() = default;
  // The learner's NormalizeSpec: {stage, preset, seed, variant, config} with defaults filled in,
  // or an invalid_spec error naming the field.
  virtual Result<nlohmann::json> Normalize(const nlohmann::json& learning_spec) const = 0;
  // The learner's RunJob.
  virtual learner::RunResult Run(const learner::RunRequest& request,
                                 const learner::RunHooks& hooks) = 0;
  // The steps a job of this normalized spec runs in all, as its progress will report them (the
  // learner's config.total_steps); 0 when the spec names none (an evaluation).
  virtual int64_t TotalSteps(const nlohmann::json& spec) const {
    const auto config = spec.find("config");
    if (config == spec.end() || !config->is_object()) return 0;
    const auto steps = config->find("total_steps");
    return steps != config->end() && steps->is_number_integer() ? steps->get<int64_t>() : 0;
  }
  // This CPU's rates for a normalized prior or target spec's trainer, on one thread (the
  // learner's MeasureRunRates: about a second of calibration), for a dry run's cost estimate;
  // an error when this runner cannot tell.
  virtual Result<learner::RunRates> MeasureRates(const nlohmann::json& learning_spec) const {
    return Status(ErrorCode::kInternal, "this runner cannot measure its rates");
  }
};

// The in-process learner.
std::unique_ptr<JobRunner> MakeLearnerRunner();

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_RUNNER_H_
