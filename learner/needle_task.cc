#include "learner/needle_task.h"

#include <algorithm>

#include "learner/seeds.h"
#include "sim/env.h"

namespace needlerl::learner {
namespace {

int FieldOffset(std::string_view name) {
  for (const sim::ObsField& f : sim::ObservationLayout()) {
    if (f.name == name) return f.offset;
  }
  return -1;
}

// The sim task of `options`, with the grasp mode parsed from options.grasp.
sim::TaskConfig TaskConfigOf(const NeedleTaskOptions& options, sim::GraspMode grasp) {
  sim::TaskConfig c = sim::DefaultTaskConfig(
      options.pick_and_place ? sim::TaskKind::kNeedlePickAndPlace : sim::TaskKind::kNeedleReach);
  if (options.success_threshold_m > 0) c.success_threshold_m = options.success_threshold_m;
  if (options.max_steps > 0) c.max_steps = options.max_steps;
  c.terminate_on_success = options.terminate_on_success;
  // NeedleReach keeps the default grasp mode (its tip reaches the needle, it never grasps).
  if (options.pick_and_place) c.grasp = grasp;
  return c;
}

class NeedleTask : public GoalTask {
 public:
  NeedleTask(const NeedleTaskOptions& options, sim::GraspMode grasp)
      : reach_(sim::DefaultTaskConfig(sim::TaskKind::kNeedleReach)),
        place_(sim::DefaultTaskConfig(sim::TaskKind::kNeedlePickAndPlace)),
        channel_(options.pick_and_place ? 1 : 0) {
    (options.pick_and_place ? place_ : reach_) = TaskConfigOf(options, grasp);
    place_.grasp = grasp;
    const sim::TaskConfig& own = options.pick_and_place ? place_ : reach_;
    env_ = std::make_unique<sim::Env>(own);
    planner_ = std::make_unique<sim::Planner>(own);
    spec_.obs_dim = sim::kObsDim;
    spec_.goal_dim = sim::kGoalDim;
    spec_.action_dim = sim::kActionDim;
    spec_.action_bound = sim::kActionBound;
    spec_.max_steps = own.max_steps;
    spec_.success_terminates = own.terminate_on_success;
    spec_.achieved_offset = {FieldOffset("tip_pos"), FieldOffset("needle_point")};
    spec_.desired_offset = {FieldOffset("needle_point"), -1};
  }

  const TaskSpec& spec() const override { return spec_; }
  int channel() const override { return channel_; }

  TaskObservation Reset(uint64_t seed) override {
    last_ = env_->Reset(seed);
    planner_->Reset();
    return Convert(last_);
  }

  bool ScriptedAction(std::span<float> action) override {
    const sim::Action a = planner_->Act(last_);
    for (int k = 0; k < sim::kActionDim; ++k) action[k] = static_cast<float>(a[k]);
    return true;
  }

  TaskStep Step(std::span<const float> action) override {
    sim::Action a{};
    for (int k = 0; k < sim::kActionDim; ++k) a[k] = action[k];
    const sim::StepResult r = env_->Step(a);
    last_ = r.observation;
    TaskStep step;
    step.observation = Convert(r.observation);
    step.reward = r.reward;
    step.success = r.success;
    step.terminated = r.terminated;
    step.truncated = r.truncated;
    step.status = r.status;
    return step;
  }

  bool IsSuccess(int channel, std::span<const float> achieved,
                 std::span<const float> desired) const override {
    const sim::Vec3 a{achieved[0], achieved[1], achieved[2]};
    const sim::Vec3 d{desired[0], desired[1], desired[2]};
    return sim::IsSuccess(channel == 0 ? reach_ : place_, a, d);
  }

  void StartRecording() override { env_->StartRecording(); }
  nlohmann::json StopRecording() override { return env_->StopRecording(); }

 private:
  static TaskObservation Convert(const sim::Observation& o) {
    TaskObservation t;
    std::transform(o.obs.begin(), o.obs.end(), t.obs.begin(),
                   [](double v) { return static_cast<float>(v); });
    for (int k = 0; k < sim::kGoalDim; ++k) {
      t.desired[0][k] = static_cast<float>(o.goal_needle[k]);
      t.desired[1][k] = static_cast<float>(o.goal_place[k]);
    }
    return t;
  }

  sim::TaskConfig reach_, place_;
  int channel_;
  TaskSpec spec_;
  std::unique_ptr<sim::Env> env_;
  std::unique_ptr<sim::Planner> planner_;
  sim::Observation last_;  // for the planner
};

}  // namespace

Result<std::unique_ptr<GoalTask>> MakeNeedleTask(const NeedleTaskOptions& options) {
  const Result<sim::GraspMode> grasp = sim::ParseGraspMode(options.grasp);
  if (!grasp.ok()) return grasp.status();
  return std::unique_ptr<GoalTask>(std::make_unique<NeedleTask>(options, *grasp));
}

Result<TestEpisodeReference> MeasureTestEpisodes(const NeedleTaskOptions& options, int episodes) {
  const Result<sim::GraspMode> grasp = sim::ParseGraspMode(options.grasp);
  if (!grasp.ok()) return grasp.status();
  if (episodes < 1) return InvalidArgumentError("episodes: must be at least 1");
  const sim::TaskConfig config = TaskConfigOf(options, *grasp);
  sim::Env env(config);
  sim::Planner planner(config);
  TestEpisodeReference r;
  r.episodes = episodes;
  for (int i = 0; i < episodes; ++i) {
    sim::Observation o = env.Reset(EvaluationSeed(SeedRange::kTest, static_cast<uint64_t>(i)));
    planner.Reset();
    r.kinematic_minimum_steps += sim::KinematicMinimumSteps(config, o);
    int steps = 0;
    bool success = false;
    while (steps < config.max_steps) {
      const sim::StepResult step = env.Step(planner.Act(o));
      o = step.observation;
      ++steps;
      success = step.success;
      if (!step.status.ok() || step.terminated || step.truncated) break;
    }
    r.planner_steps += steps;
    r.planner_success_rate += success ? 1 : 0;
  }
  r.kinematic_minimum_steps /= episodes;
  r.planner_steps /= episodes;
  r.planner_success_rate /= episodes;
  return r;
}

}  // namespace needlerl::learner
