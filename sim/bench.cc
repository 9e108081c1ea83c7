// `needlerl bench sim`: one core, NeedlePickAndPlace, random actions and the scripted planner.
#include "sim/bench.h"

#include <time.h>

#include <chrono>

#include <nlohmann/json.hpp>

#include "sim/env.h"
#include "sim/kinematics.h"
#include "sim/rng.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

// Time is this thread's CPU time, so the figure is per core even on a busy shared machine;
// wall time is reported beside it.
struct Clock {
  struct time_point {
    double cpu_s;
    std::chrono::steady_clock::time_point wall;
  };
  static time_point now() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return {ts.tv_sec + 1e-9 * ts.tv_nsec, std::chrono::steady_clock::now()};
  }
};

double Seconds(Clock::time_point since) { return Clock::now().cpu_s - since.cpu_s; }
double WallSeconds(Clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since.wall).count();
}

struct Run {
  long steps = 0;
  int episodes = 0;
  int successes = 0;
  int lifted = 0, held = 0, slipped = 0;  // RunPlanner's episodes, as in the learner's evaluation
  double seconds = 0.0;                   // stepping only (resets excluded)
  double reset_seconds = 0.0;
  double wall_seconds = 0.0;
};

// Random actions in [-0.5, 0.5]^5 for `episodes` full episodes.
Run RunRandom(const TaskConfig& config, int episodes) {
  Env env(config);
  Rng rng(12345);
  Run run;
  for (int e = 0; e < episodes; ++e) {
    const Clock::time_point reset_start = Clock::now();
    env.Reset(1000 + e);
    run.reset_seconds += Seconds(reset_start);
    const Clock::time_point start = Clock::now();
    for (int t = 0; t < config.max_steps; ++t) {
      Action a;
      for (double& v : a) v = rng.Uniform(-kActionBound, kActionBound);
      const StepResult r = env.Step(a);
      ++run.steps;
      if (r.terminated || !r.status.ok()) break;
    }
    run.seconds += Seconds(start);
    run.wall_seconds += WallSeconds(start);
    ++run.episodes;
  }
  return run;
}

Run RunPlanner(const TaskConfig& config, int episodes) {
  Env env(config);
  Planner planner(config);
  Run run;
  for (int e = 0; e < episodes; ++e) {
    const Clock::time_point reset_start = Clock::now();
    Observation o = env.Reset(e);
    planner.Reset();
    run.reset_seconds += Seconds(reset_start);
    const double rest_z = o.obs[9];
    bool lifted = false, up = false, slipped = false;
    const Clock::time_point start = Clock::now();
    for (int t = 0; t < config.max_steps; ++t) {
      const StepResult r = env.Step(planner.Act(o));
      ++run.steps;
      o = r.observation;
      up = o.obs[9] - rest_z >= 0.010;
      slipped = slipped || (lifted && !up);
      lifted = lifted || up;
      if (r.success) ++run.successes;
      if (r.terminated || !r.status.ok()) break;
    }
    run.lifted += lifted;
    run.held += lifted && up;
    run.slipped += slipped;
    run.seconds += Seconds(start);
    run.wall_seconds += WallSeconds(start);
    ++run.episodes;
  }
  return run;
}

// Microseconds per substep with the full solver running: jaws pinching the needle on the pad
// (jaw and pad contacts, hinges), the costliest case, which the fast paths never take.
double SolverSubstepUs() {
  World world(GraspMode::kFriction);
  world.PlaceNeedle(0.0, -0.02, 0.0);
  const Eigen::Isometry3d grip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, TipPadFloorM()), kPi);
  world.PlaceArm(grip, 40 * kDeg);
  world.SetJawClosing(true);
  constexpr int kSubsteps = 4800;
  const Clock::time_point start = Clock::now();
  for (int k = 0; k < kSubsteps; ++k) world.Substep(grip, grip);
  return 1e6 * Seconds(start) / kSubsteps;
}

// Per grasp mode: random actions and the planner, each episode's lift, hold and slip as the
// learner's evaluation counts them (needle point 1 cm above its rest).
nlohmann::json ModeCosts() {
  nlohmann::json modes = nlohmann::json::object();
  for (std::string_view name : GraspModeNames()) {
    TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
    config.grasp = ParseGraspMode(name).value();
    const Run random = RunRandom(config, 20);
    const Run planner = RunPlanner(config, 50);
    modes[std::string(name)] = {
        {"random_env_steps_per_s", random.steps / random.seconds},
        {"planner_env_steps_per_s", planner.steps / planner.seconds},
        {"planner_success_rate", static_cast<double>(planner.successes) / planner.episodes},
        {"planner_mean_episode_length", static_cast<double>(planner.steps) / planner.episodes},
        {"planner_lift_rate", static_cast<double>(planner.lifted) / planner.episodes},
        {"planner_hold_rate", static_cast<double>(planner.held) / planner.episodes},
        {"planner_slip_rate", static_cast<double>(planner.slipped) / planner.episodes}};
  }
  return modes;
}

}  // namespace

int RunBench(std::ostream& out) {
  const TaskConfig config = DefaultTaskConfig(TaskKind::kNeedlePickAndPlace);
  const Run random = RunRandom(config, 40);
  const Run planner = RunPlanner(config, 200);
  TaskConfig friction = config;
  friction.grasp = GraspMode::kFriction;
  const Run planner_friction = RunPlanner(friction, 100);
  const double random_rate = random.steps / random.seconds;
  const nlohmann::json result = {
      {"task", TaskName(config.task)},
      {"grasp", GraspModeName(config.grasp)},
      {"threads", 1},
      {"clock", "thread CPU time (wall_env_steps_per_s: wall clock)"},
      {"random",
       {{"env_steps_per_s", random_rate},
        {"wall_env_steps_per_s", random.steps / random.wall_seconds},
        {"steps", random.steps},
        {"episodes", random.episodes},
        {"reset_ms", 1e3 * random.reset_seconds / random.episodes}}},
      {"planner",
       {{"env_steps_per_s", planner.steps / planner.seconds},
        {"wall_env_steps_per_s", planner.steps / planner.wall_seconds},
        {"steps", planner.steps},
        {"episodes", planner.episodes},
        {"success_rate", static_cast<double>(planner.successes) / planner.episodes}}},
      {"planner_friction",
       {{"env_steps_per_s", planner_friction.steps / planner_friction.seconds},
        {"episodes", planner_friction.episodes},
        {"success_rate",
         static_cast<double>(planner_friction.successes) / planner_friction.episodes}}},
      {"substeps_per_step", SubstepsPerStep()},
      {"substep_s", StepDurationS() / SubstepsPerStep()},
      {"substep_us", 1e6 / (random_rate * SubstepsPerStep())},
      {"solver_substep_us", SolverSubstepUs()},
      {"grasp_modes", ModeCosts()},
  };
  out << result.dump() << "\n";
  return 0;
}

}  // namespace needlerl::sim
