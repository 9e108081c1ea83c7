// The in-process learner behind the JobRunner seam (runner.h).
#include "learner/cost_model.h"
#include "learner/job.h"
#include "server/jobs/runner.h"

namespace needlerl::server {
namespace {

class LearnerRunner : public JobRunner {
 public:
  Result<nlohmann::json> Normalize(const nlohmann::json& learning_spec) const override {
    return learner::NormalizeSpec(learning_spec);
  }
  learner::RunResult Run(const learner::RunRequest& request,
                         const learner::RunHooks& hooks) override {
    return learner::RunJob(request, hooks);
  }
  Result<learner::RunRates> MeasureRates(const nlohmann::json& learning_spec) const override {
    return learner::MeasureRunRates(learning_spec);
  }
};

}  // namespace

std::unique_ptr<JobRunner> MakeLearnerRunner() { return std::make_unique<LearnerRunner>(); }

}  // namespace needlerl::server
