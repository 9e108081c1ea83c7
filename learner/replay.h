// The episode-structured hindsight replay buffer (the method's Fig. 3).
//
// Storage, compact float32: per episode of T steps, the T + 1 scene observations, the T actions,
// and each channel's desired goal when it is constant over the episode. Achieved goals (tip,
// needle point) and observation-derived desired goals (g1, the needle point now) are read back
// from the stored observations through the task's TaskSpec offsets, so nothing is stored twice.
// For NeedleReach / NeedlePickAndPlace that is (17 + 5) · 4 = 88 bytes per step plus
// (17 + 2 · 3) · 4 = 92 bytes per episode: about 90 bytes per step at T = 50.
//
// Sampling: B episodes uniformly, one step t uniformly in each; with probability future_p the
// learned channel's goal is replaced by the achieved goal at a uniform future step t' ∈ (t, T];
// reward and `terminated` are recomputed with the task's pure IsSuccess. The other channel's
// goal is returned unrelabelled (stage 2's prior critic reads (obs, g1)).
//
// Thread safety: not thread-safe.
#ifndef NEEDLERL_LEARNER_REPLAY_H_
#define NEEDLERL_LEARNER_REPLAY_H_

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "learner/mlp.h"
#include "learner/rng.h"
#include "learner/task.h"

namespace needlerl::learner {

// One collected episode.
struct Episode {
  uint64_t seed = 0;                         // the task seed it was reset with
  int length = 0;                            // T, the number of actions
  std::vector<float> obs;                    // (T + 1) × obs_dim, row per step
  std::vector<float> actions;                // T × action_dim, row per step
  std::array<Goal, kNumChannels> desired{};  // constant-over-episode desired goals
};

// A training batch, one column per sample.
struct Batch {
  MatrixT<float> obs;         // obs_dim × B, at t
  MatrixT<float> obs_next;    // obs_dim × B, at t + 1
  MatrixT<float> goal;        // goal_dim × B, the learned channel's goal (maybe relabelled)
  MatrixT<float> other_goal;  // goal_dim × B, the other channel's desired goal at t
  MatrixT<float> action;      // action_dim × B
  MatrixT<float> reward;      // 1 × B, recomputed: Reward(achieved at t + 1, goal)
  MatrixT<float> terminated;  // 1 × B, recomputed: IsSuccess(achieved at t + 1, goal), where
                              // the task's success_terminates
  int relabelled = 0;         // how many samples got a future goal
  void Resize(const TaskSpec& spec, int batch_size);
};

class HerBuffer {
 public:
  // capacity_steps: oldest episodes are dropped whole to stay at or below this many steps.
  HerBuffer(const TaskSpec& spec, int64_t capacity_steps);

  void Store(Episode episode);
  int64_t num_steps() const { return num_steps_; }
  int64_t num_episodes() const { return static_cast<int64_t>(episodes_.size()); }
  // Episodes ever stored (dropped ones included).
  int64_t total_stored() const { return total_stored_; }
  const Episode& episode(int64_t i) const { return episodes_[i]; }
  // Bytes of float payload per stored step, averaged over what is in the buffer.
  double BytesPerStep() const;

  // Fills `batch` (resized to batch_size) by HER sampling on `channel`.
  void Sample(const GoalTask& task, int channel, int batch_size, double future_p, Rng& rng,
              Batch& batch) const;

  // The goal of `channel` at step t of `episode` as the learner sees it (desired goal, from obs
  // or the episode constant), and the achieved goal at step t (0..T).
  static const float* DesiredGoal(const TaskSpec& spec, const Episode& episode, int channel, int t);
  static const float* AchievedGoal(const TaskSpec& spec, const Episode& episode, int channel,
                                   int t);

 private:
  TaskSpec spec_;
  int64_t capacity_steps_;
  std::deque<Episode> episodes_;
  int64_t num_steps_ = 0;
  int64_t total_stored_ = 0;
};

// Appends `episode` to `out` as one self-delimiting, checksummed record of the episode log.
void AppendEpisodeRecord(const Episode& episode, std::string& out);
// Parses the record at `offset` of `data`; returns it and advances `offset`, or std::nullopt if
// the record is truncated or fails its checksum (a partial write at the end of the log).
std::optional<Episode> ParseEpisodeRecord(std::string_view data, size_t& offset);

// CRC-32 (IEEE), for episode records and checkpoints.
uint32_t Crc32(std::string_view data, uint32_t crc = 0);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_REPLAY_H_
