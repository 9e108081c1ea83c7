// The seam between the daemon and whatever trains: validating the learning part of a spec and
// running one job through learner::RunHooks. The local implementation calls the learner in
// process (learner_runner.cc); tests use a double; a remote executor can be another one.
//
// Thread safety: implementations must allow Run() on several threads at once (one job each).
#ifndef NEEDLERL_SERVER_RUNNER_H_
#define NEEDLERL_SERVER_RUNNER_H_

#include <memory>
#include <variant>

#include <nlohmann/json.hpp>

#include "learner/job.h"

namespace needlerl::server {

class JobRunner {
 public:
  virtual ~JobRunner() = default;
  // The learner's NormalizeSpec: {stage, preset, seed, variant, config} with defaults filled in.
  virtual std::variant<nlohmann::json, learner::SpecError> Normalize(
      const nlohmann::json& learning_spec) const = 0;
  // The learner's RunJob.
  virtual learner::RunResult Run(const learner::RunRequest& request,
                                 const learner::RunHooks& hooks) = 0;
};

// The in-process learner.
std::unique_ptr<JobRunner> MakeLearnerRunner();

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_RUNNER_H_
