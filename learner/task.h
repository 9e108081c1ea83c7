// The learner's view of a goal-conditioned task: reset, step, the pure success test that
// hindsight relabelling calls on stored goals, and where the goals sit in the observation.
//
// Goal channels: a task has two desired goals, channel 0 (g1; NeedleReach learns it, achieved by
// the tip) and channel 1 (g2; NeedlePickAndPlace learns it, achieved by the needle point). Each
// channel's achieved goal is a slice of the scene observation; its desired goal is either a slice
// of the observation too (g1 is "the needle point now") or constant over an episode (g2). This is
// what lets the replay buffer store only observations and actions per step.
//
// Thread safety: a GoalTask is not thread-safe (it owns a simulation); IsSuccess is pure.
#ifndef NEEDLERL_LEARNER_TASK_H_
#define NEEDLERL_LEARNER_TASK_H_

#include <array>
#include <cstdint>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace needlerl::learner {

inline constexpr int kMaxObsDim = 32;
inline constexpr int kMaxGoalDim = 4;
inline constexpr int kMaxActionDim = 8;
inline constexpr int kNumChannels = 2;

// The fixed shape of a task.
struct TaskSpec {
  int obs_dim = 0;
  int goal_dim = 0;
  int action_dim = 0;
  double action_bound = 1.0;  // every action component lies in [-action_bound, action_bound]
  int max_steps = 0;          // episodes are truncated (not terminated) after this many steps
  // Success ends an episode, and the critic's target treats it as terminal; false: episodes run
  // to max_steps, and a success is a step like any other (reward 0) whose future still counts.
  bool success_terminates = true;
  // Per channel: offset of the achieved goal in the observation.
  std::array<int, kNumChannels> achieved_offset{};
  // Per channel: offset of the desired goal in the observation, or -1 if it is constant over an
  // episode (then it comes with each observation in TaskObservation::desired).
  std::array<int, kNumChannels> desired_offset{-1, -1};
};

using Goal = std::array<float, kMaxGoalDim>;

// What the agent sees: the scene observation and both desired goals (valid for every channel,
// whether or not the channel's goal is also a slice of obs).
struct TaskObservation {
  std::array<float, kMaxObsDim> obs{};
  std::array<Goal, kNumChannels> desired{};
};

struct TaskStep {
  TaskObservation observation;
  double reward = -1.0;     // of the task's own channel
  bool success = false;     // of the task's own channel
  bool terminated = false;  // success ends the episode
  bool truncated = false;   // max_steps reached
  Status status;            // not OK: the simulation failed; the episode is over
};

class GoalTask {
 public:
  virtual ~GoalTask() = default;
  virtual const TaskSpec& spec() const = 0;
  // The channel whose success ends this task's episodes.
  virtual int channel() const = 0;
  // Starts an episode drawn from `seed`; same seed, same episode.
  virtual TaskObservation Reset(uint64_t seed) = 0;
  // Applies `action` (action_dim values, clipped by the task to the bound).
  virtual TaskStep Step(std::span<const float> action) = 0;
  // Pure: is `achieved` within the success threshold of `desired` on `channel`?
  virtual bool IsSuccess(int channel, std::span<const float> achieved,
                         std::span<const float> desired) const = 0;
  // Sparse reward of the method: 0 on success, else −1.
  float Reward(int channel, std::span<const float> achieved, std::span<const float> desired) const {
    return IsSuccess(channel, achieved, desired) ? 0.0f : -1.0f;
  }
  // The scripted planner's action (action_dim values) for the current state of the episode, for
  // demonstration preloading; false if the task has no planner. Call after Reset and each Step.
  virtual bool ScriptedAction(std::span<float> /*action*/) { return false; }
  // Optional episode recording (sim's recording JSON); the default records nothing.
  virtual void StartRecording() {}
  virtual nlohmann::json StopRecording() { return nlohmann::json(); }
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_TASK_H_
