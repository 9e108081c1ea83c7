#include "sim/env.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <nlohmann/json.hpp>

#include "sim/kinematics.h"
#include "sim/rng.h"
#include "sim/world.h"

namespace needlerl::sim {
namespace {

// Tip workspace, start pose and place-goal height of sim.md.
const Eigen::Vector3d kWorkspaceLo(-0.05, -0.05, -0.003);
const Eigen::Vector3d kWorkspaceHi(0.05, 0.05, 0.064);
const Eigen::Vector3d kTipStart(-0.05, 0.05, 0.0387);
constexpr double kStartYaw = kPi;
constexpr double kPlaceGoalZ = 0.034;
constexpr double kPlaceGoalStd = 0.01;
// One env step: 0.2 s of simulated time.
constexpr double kStepS = 0.2;
constexpr int kSubsteps = static_cast<int>(kStepS / kSubstepS + 0.5);
// Action scales: 2 * a * 0.01 m, 2 * a * pi/6 rad.
constexpr double kMoveScaleM = 2.0 * 0.01;
constexpr double kYawScaleRad = 2.0 * kPi / 6.0;
// At most this many env steps of stillness let the needle settle after a reset.
constexpr int kSettleSteps = 4;

constexpr std::array<ObsField, 6> kLayout = {{
    {"tip_pos", 0, 3},
    {"tip_rpy", 3, 3},
    {"jaw_angle", 6, 1},
    {"needle_point", 7, 3},
    {"needle_point_minus_tip", 10, 3},
    {"needle_quat", 13, 4},
}};

Vec3 ToVec3(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

std::string_view TaskName(TaskKind task) {
  return task == TaskKind::kNeedleReach ? "NeedleReach" : "NeedlePickAndPlace";
}

std::optional<TaskKind> ParseTaskName(std::string_view name) {
  if (name == "NeedleReach") return TaskKind::kNeedleReach;
  if (name == "NeedlePickAndPlace") return TaskKind::kNeedlePickAndPlace;
  return std::nullopt;
}

std::span<const ObsField> ObservationLayout() { return kLayout; }

double StepDurationS() { return kStepS; }
int SubstepsPerStep() { return kSubsteps; }

TaskConfig DefaultTaskConfig(TaskKind task) {
  TaskConfig config;
  config.task = task;
  if (task == TaskKind::kNeedlePickAndPlace) {
    config.max_steps = 100;
    config.success_threshold_m = 0.005;
  }
  return config;
}

bool IsSuccess(const TaskConfig& config, const Vec3& achieved, const Vec3& desired) {
  double d = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double diff = achieved[i] - desired[i];
    d += config.norm == GoalNorm::kL1 ? std::abs(diff) : diff * diff;
  }
  if (config.norm == GoalNorm::kL2) d = std::sqrt(d);
  return d < config.success_threshold_m;
}

double ComputeReward(const TaskConfig& config, const Vec3& achieved, const Vec3& desired) {
  return IsSuccess(config, achieved, desired) ? 0.0 : -1.0;
}

const Vec3& Observation::achieved(TaskKind task) const {
  return task == TaskKind::kNeedleReach ? achieved_tip : achieved_needle;
}

const Vec3& Observation::desired(TaskKind task) const {
  return task == TaskKind::kNeedleReach ? goal_needle : goal_place;
}

struct Env::State {
  explicit State(const TaskConfig& c) : config(c), world(c.grasp) {}

  // Fixed for the Env's life.
  const TaskConfig config;
  // The needle world, its grasp under config.grasp.
  World world;

  // The episode: its generator and seed, the arm's commanded pose, the place goal and whether
  // the physics diverged. Reset starts it afresh.
  struct Episode {
    Rng rng{0};
    uint64_t seed = 0;
    int step_count = 0;
    Joints q{};
    Eigen::Vector3d tip = kTipStart;
    double yaw_rad = kStartYaw;  // continuous (not wrapped), follows q4
    Eigen::Vector3d goal_place = Eigen::Vector3d::Zero();
    Status error;  // OK until the physics diverges, then the episode's error until Reset
  };
  Episode episode;

  // The record of the episode's steps, kept between StartRecording and StopRecording.
  struct Recording {
    bool on = false;
    nlohmann::json record;
  };
  Recording recording;

  Observation Observe() const;
  void Record(const Observation& obs, double reward, bool success);
  bool RunSubsteps(const Eigen::Vector3d& tip_to, double yaw_to);
};

Observation Env::State::Observe() const {
  Observation o;
  const Eigen::Isometry3d tip_pose = PsmForward(episode.q);
  const Eigen::Vector3d tip_m = tip_pose.translation();
  const Eigen::Vector3d rpy = RollPitchYaw(tip_pose.linear());
  const Eigen::Vector3d point = world.NeedlePoint();
  Eigen::Quaterniond quat = world.NeedleOrientation();
  if (quat.w() < 0) quat.coeffs() = -quat.coeffs();
  const Eigen::Vector3d rel = point - tip_m;
  double* v = o.obs.data();
  for (int i = 0; i < 3; ++i) {
    v[0 + i] = tip_m[i];
    v[3 + i] = rpy[i];
    v[7 + i] = point[i];
    v[10 + i] = rel[i];
  }
  v[6] = world.JawAngle();
  v[13] = quat.w();
  v[14] = quat.x();
  v[15] = quat.y();
  v[16] = quat.z();
  o.achieved_tip = ToVec3(tip_m);
  o.achieved_needle = ToVec3(point);
  o.goal_needle = ToVec3(point);
  o.goal_place = ToVec3(episode.goal_place);
  return o;
}

void Env::State::Record(const Observation& obs, double reward, bool success) {
  if (!recording.on) return;
  const Eigen::Quaterniond quat(obs.obs[13], obs.obs[14], obs.obs[15], obs.obs[16]);
  recording.record["steps"].push_back({
      {"tip_pos", {obs.obs[0], obs.obs[1], obs.obs[2]}},
      {"tip_yaw", obs.obs[5]},
      {"jaw_angle", obs.obs[6]},
      {"needle_pos", {obs.obs[7], obs.obs[8], obs.obs[9]}},
      {"needle_centre", Json(world.NeedleCentre())},
      {"needle_quat", {quat.w(), quat.x(), quat.y(), quat.z()}},
      {"reward", reward},
      {"success", success},
  });
}

bool Env::State::RunSubsteps(const Eigen::Vector3d& tip_to, double yaw_to) {
  // The tip moves in a straight line at constant speed, the yaw at a constant rate.
  const Eigen::Vector3d tip_from = episode.tip;
  const double yaw_from = episode.yaw_rad;
  Eigen::Isometry3d from = ToolDownPose(tip_from, yaw_from);
  for (int k = 1; k <= kSubsteps; ++k) {
    const double s = static_cast<double>(k) / kSubsteps;
    const Eigen::Isometry3d to =
        ToolDownPose(tip_from + s * (tip_to - tip_from), yaw_from + s * (yaw_to - yaw_from));
    if (!world.Substep(from, to)) return false;
    from = to;
  }
  return true;
}

Env::Env(const TaskConfig& config) : state_(std::make_unique<State>(config)) {}
Env::~Env() = default;

const TaskConfig& Env::config() const { return state_->config; }
int Env::step_count() const { return state_->episode.step_count; }
double Env::jaw_angle_rad() const { return state_->world.JawAngle(); }
double Env::needle_min_z_m() const { return state_->world.NeedleMinZ(); }
std::array<double, 6> Env::joint_positions() const { return state_->episode.q; }

bool Env::grasped() const {
  const World& w = state_->world;
  if (w.grasp_joint_active()) return true;
  return w.jaw_touching(0) && w.jaw_touching(1) && w.NeedleMinZ() > 0.001;
}

int Env::grasp_binds() const { return state_->world.grasp_binds(); }
const GraspEvents& Env::grasp_events() const { return state_->world.grasp_events(); }

Observation Env::Reset(uint64_t seed) {
  State& s = *state_;
  s.episode.rng = Rng(seed);
  s.episode.seed = seed;
  s.episode.step_count = 0;
  s.episode.error = Status::Ok();
  // Needle pose, then place goal, drawn in a fixed order from the episode's generator.
  const double cx = s.episode.rng.Uniform(-0.01, 0.01);
  const double cy = s.episode.rng.Uniform(-0.01, 0.01);
  const double needle_yaw = s.episode.rng.Uniform(-kPi / 2, kPi / 2);
  for (int i = 0; i < 2; ++i) {
    s.episode.goal_place[i] =
        std::clamp(s.episode.rng.Normal() * kPlaceGoalStd, kWorkspaceLo[i], kWorkspaceHi[i]);
  }
  s.episode.goal_place.z() = kPlaceGoalZ;
  // Arm at its start pose, jaw closed.
  s.episode.tip = kTipStart;
  s.episode.yaw_rad = kStartYaw;
  s.episode.q = *PsmInverse(ToolDownPose(s.episode.tip, s.episode.yaw_rad), 0.0);
  s.world.SetJawClosing(true);
  s.world.PlaceArm(ToolDownPose(s.episode.tip, s.episode.yaw_rad), kJawLower);
  s.world.PlaceNeedle(cx, cy, needle_yaw);
  // Let the needle settle (it sleeps once still).
  for (int k = 0; k < kSettleSteps && s.world.needle_awake(); ++k) {
    if (!s.RunSubsteps(s.episode.tip, s.episode.yaw_rad)) break;
  }
  s.world.MarkNeedleRest();
  const Observation obs = s.Observe();
  if (s.recording.on) {
    s.recording.record = {{"task", TaskName(s.config.task)},
                          {"grasp", GraspModeName(s.config.grasp)},
                          {"seed", seed},
                          {"dt_s", kStepS},
                          {"goal_needle", obs.goal_needle},
                          {"goal_place", obs.goal_place},
                          {"steps", nlohmann::json::array()}};
    s.Record(obs, 0.0, false);
  }
  return obs;
}

StepResult Env::Step(const Action& action) {
  State& s = *state_;
  StepResult result;
  if (!s.episode.error.ok()) {
    result.observation = s.Observe();
    result.status = s.episode.error;
    return result;
  }
  Action a = action;
  for (double& v : a) v = std::isfinite(v) ? std::clamp(v, -kActionBound, kActionBound) : 0.0;
  // Target: measured tip plus the displacement, clipped to the workspace; yaw plus its change.
  Eigen::Vector3d target = s.episode.tip + kMoveScaleM * Eigen::Vector3d(a[0], a[1], a[2]);
  target = target.cwiseMax(kWorkspaceLo).cwiseMin(kWorkspaceHi);
  // The pad is solid. sim.md's workspace reaches 3 mm below its top, as the reference's does, but
  // there the jaws collide with the tray and a command below it only presses them onto the tray.
  // Here the arm is kinematic and the jaws have no pad contact, so the pad's reaction is a floor
  // on the tip: no part of the jaws goes below the pad's top face (the x-y workspace lies wholly
  // over the pad). Without it, jaws 3 mm down scoop the needle under the pad top.
  target.z() = std::max(target.z(), TipPadFloorM());
  double yaw_target = s.episode.yaw_rad + kYawScaleRad * a[3];
  const std::optional<Joints> q = PsmInverse(ToolDownPose(target, yaw_target), s.episode.q[3]);
  if (!q) {
    // Outside the joint limits: keep the last reachable target.
    target = s.episode.tip;
    yaw_target = s.episode.yaw_rad;
  }
  s.world.SetJawClosing(a[4] < 0.0);
  s.world.BeginGraspStep();
  const bool finite = s.RunSubsteps(target, yaw_target);
  s.world.EndGraspStep();
  if (q) s.episode.q = *q;
  s.episode.tip = PsmForward(s.episode.q).translation();
  s.episode.yaw_rad = yaw_target;
  ++s.episode.step_count;
  result.observation = s.Observe();
  if (!finite) {
    std::ostringstream msg;
    msg << "physics: non-finite state in episode seed " << s.episode.seed << " at step "
        << s.episode.step_count << " (needle or jaw position, orientation or velocity)";
    s.episode.error = DivergedError(msg.str());
    result.status = s.episode.error;
    return result;
  }
  const Observation& o = result.observation;
  result.success = IsSuccess(s.config, o.achieved(s.config.task), o.desired(s.config.task));
  result.reward = result.success ? 0.0 : -1.0;
  result.terminated = result.success && s.config.terminate_on_success;
  result.truncated = !result.terminated && s.episode.step_count >= s.config.max_steps;
  s.Record(o, result.reward, result.success);
  return result;
}

void Env::CorruptStateForTesting() { state_->world.CorruptNeedle(); }
void Env::SetShortcutsForTesting(bool enabled) { state_->world.set_shortcuts_for_testing(enabled); }

void Env::StartRecording() {
  state_->recording.on = true;
  state_->recording.record = nlohmann::json::object();
}

nlohmann::json Env::StopRecording() {
  State::Recording& r = state_->recording;
  r.on = false;
  nlohmann::json out = std::move(r.record);
  r.record = nlohmann::json::object();
  return out;
}

}  // namespace needlerl::sim
