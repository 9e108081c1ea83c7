// The needle world: a dVRK PSM arm with two jaws, a suture needle and a tray pad, simulated with
// ODE, exposed as the two goal-conditioned tasks NeedleReach and NeedlePickAndPlace.
//
// All quantities in this API are SI (metres, radians, seconds, kilograms), in the task frame:
// origin at the centre of the top face of the tray pad, z up. See ../shared/design/sim.md.
//
// Thread safety: an Env is not thread-safe; it owns all its state (ODE world, space, RNG), so
// different Envs may be used from different threads at once. The free functions are pure.
#ifndef NEEDLERL_SIM_ENV_H_
#define NEEDLERL_SIM_ENV_H_

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "sim/grasp_mode.h"

namespace needlerl::sim {

using Vec3 = std::array<double, 3>;

inline constexpr int kObsDim = 17;    // scene observation, layout in ObservationLayout()
inline constexpr int kGoalDim = 3;    // every goal is a position
inline constexpr int kActionDim = 5;  // dx, dy, dz, dyaw, jaw; each in [-0.5, 0.5]
inline constexpr double kActionBound = 0.5;

using Action = std::array<double, kActionDim>;

enum class TaskKind { kNeedleReach, kNeedlePickAndPlace };
enum class GoalNorm { kL1, kL2 };

// Names used in specs and JSON: "NeedleReach", "NeedlePickAndPlace" (the grasp modes' are in
// sim/grasp_mode.h).
std::string_view TaskName(TaskKind task);
std::optional<TaskKind> ParseTaskName(std::string_view name);

// One named slice of the 17-value scene observation.
struct ObsField {
  std::string_view name;  // e.g. "tip_pos"
  int offset;
  int size;
};
// tip_pos(3) tip_rpy(3) jaw_angle(1) needle_point(3) needle_point_minus_tip(3) needle_quat(4).
// Conventions: tip_rpy is Z-Y-X roll, pitch, yaw of the tip frame (z along the tool, x along the
// jaw hinge) with roll and yaw wrapped to [0, 2 pi), so tool-down reads (pi, 0, yaw) and the
// start yaw pi is far from the wrap; jaw_angle is the total opening (rad, [-20, 80] deg);
// needle_quat is (w, x, y, z) of the needle frame (arc in its x-y plane, needle point on +y,
// x along the wire at the needle point), sign chosen so that w >= 0.
std::span<const ObsField> ObservationLayout();

// Simulated time of one env step (0.2 s) and the fixed physics substeps it is made of.
double StepDurationS();
int SubstepsPerStep();

// Fixed parameters of a task; an Env never changes them.
struct TaskConfig {
  TaskKind task = TaskKind::kNeedleReach;
  GraspMode grasp = GraspMode::kAssistedRechecked;
  int max_steps = 50;                   // 50 for NeedleReach, 100 for NeedlePickAndPlace
  double success_threshold_m = 0.0008;  // 0.0008 for NeedleReach, 0.005 for NeedlePickAndPlace
  GoalNorm norm = GoalNorm::kL1;
  // true: success ends the episode (sim.md). false: as the reference (SurRoL's step returns
  // done = False; gym's time limit ends every episode at max_steps): the episode runs on,
  // rewarding 0 each step the goal is met, and what counts is whether it is met at the end.
  bool terminate_on_success = true;
};
TaskConfig DefaultTaskConfig(TaskKind task);

// Pure goal functions, used by the env and by hindsight relabelling on stored goals.
// Reward is sparse: 0 when IsSuccess, else -1.
bool IsSuccess(const TaskConfig& config, const Vec3& achieved, const Vec3& desired);
double ComputeReward(const TaskConfig& config, const Vec3& achieved, const Vec3& desired);

// What the agent sees after a reset or a step. Both tasks fill every field:
//   achieved_tip    = tip position            (NeedleReach's achieved goal)
//   achieved_needle = needle point position   (NeedlePickAndPlace's achieved goal)
//   goal_needle     = g1, the needle point now (NeedleReach's desired goal)
//   goal_place      = g2, the place goal       (NeedlePickAndPlace's desired goal)
struct Observation {
  std::array<double, kObsDim> obs{};
  Vec3 achieved_tip{};
  Vec3 achieved_needle{};
  Vec3 goal_needle{};
  Vec3 goal_place{};
  // The achieved and desired goal of this env's task (tip/g1 or needle/g2).
  const Vec3& achieved(TaskKind task) const;
  const Vec3& desired(TaskKind task) const;
};

struct StepResult {
  Observation observation;
  double reward = -1.0;
  bool success = false;
  bool terminated = false;  // success ends the episode (unless terminate_on_success is false)
  bool truncated = false;   // max_steps reached without success (not terminal for learning)
  // OK, or a diverged error when the physics produced a non-finite state (its message names the
  // episode seed and step). After an error the episode is over; the Env must be Reset before the
  // next Step, which until then returns the same error.
  Status status;
};

class Env {
 public:
  explicit Env(const TaskConfig& config);
  ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const TaskConfig& config() const;

  // Starts an episode: the arm at its start pose, the needle dropped and settled on the pad at a
  // pose drawn from `seed`, the place goal drawn from `seed`. Same seed -> same episode. Must be
  // called before the first Step.
  Observation Reset(uint64_t seed);

  // Applies one action (clipped to [-0.5, 0.5]) for 0.2 s of simulated time. The tip target is
  // clipped to the workspace of sim.md and floored at the height where the jaws touch the pad's
  // top face (the pad is solid; see env.cc).
  StepResult Step(const Action& action);

  int step_count() const;
  // True while the needle is held by the jaws (fixed joint in assisted mode, or lifted by
  // friction with both jaws touching it).
  bool grasped() const;
  // Assisted-grasp joints made this episode (0 in friction mode).
  int grasp_binds() const;
  // What the grasp joint did this episode.
  const GraspEvents& grasp_events() const;
  // Current joint positions q1..q6 (rad or m) and jaw opening (rad).
  std::array<double, 6> joint_positions() const;
  double jaw_angle_rad() const;
  // Height of the needle's lowest point above the pad top (m); never meaningfully negative.
  double needle_min_z_m() const;

  // For tests of the error path: makes the needle's state non-finite, as diverged physics would,
  // so that the next Step must report an error.
  void CorruptStateForTesting();
  // For tests: false sends every substep through the full solver (the reference the world's
  // shortcuts must reproduce); true (the default) lets the shortcuts run.
  void SetShortcutsForTesting(bool enabled);

  // Recording: every Reset and Step after StartRecording is kept until StopRecording, as JSON
  // {"task", "grasp", "seed", "dt_s", "goal_needle", "goal_place", "steps": [{"tip_pos",
  // "tip_yaw", "jaw_angle", "needle_pos", "needle_centre", "needle_quat", "reward",
  // "success"}...]}. needle_pos is the needle point, needle_centre the arc centre, needle_quat
  // (w, x, y, z); steps[0] is the state after Reset (reward 0, success false). A Reset while
  // recording starts the record afresh.
  void StartRecording();
  nlohmann::json StopRecording();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Scripted waypoint controller for both tasks (tests and demonstration baselines).
// Not thread-safe; one per Env. Reset at every episode start.
class Planner {
 public:
  explicit Planner(const TaskConfig& config);
  void Reset();
  Action Act(const Observation& observation);

 private:
  TaskConfig config_;
  int phase_ = 0;
  int phase_steps_ = 0;
  double yaw_target_rad_ = 0.0;
};

// The fewest env steps in which an episode can succeed from its reset observation, by the
// planner's strategy at the action bound: reach the grasp pose (the tip on the needle point at
// the wire's underside, floored at the pad, the jaws across the wire: yaw or yaw + pi, whichever
// is nearer) at 1 cm a step per axis, turning 30 deg a step meanwhile; one step closing the jaws;
// then carry the needle point, which moves with the tip, at 1 cm a step per axis until it is
// within the success threshold of the place goal (the task's norm). NeedleReach: the tip to
// within the threshold of g1. It ignores the jaws' opening (under a step, done on the way) and
// grasps away from the needle point; with success ending the episode, a policy's mean length
// over the same episodes divided by theirs says how far from the bound it acts.
int KinematicMinimumSteps(const TaskConfig& config, const Observation& reset);

// Library versions this build uses, for `needlerl version`.
std::string OdeVersion();

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_ENV_H_
