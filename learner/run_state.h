// What a training run has done so far, apart from its config: the Trainer's counters, its
// training statistics since the last evaluation and its evaluation history (RunState), and the
// values it reports (Metric, EvalResult). The networks, the generators and the replay buffer are
// the rest of a run's state; the checkpoint holds all of it but the buffer (trainer.h).
//
// Thread safety: plain values.
#ifndef NEEDLERL_LEARNER_RUN_STATE_H_
#define NEEDLERL_LEARNER_RUN_STATE_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace needlerl::learner {

struct Metric {
  int64_t step;
  std::string name;
  double value;
};

struct EvalResult {
  double success_rate = 0;
  double mean_length = 0;
  double mean_return = 0;
  // Stage 2 (else 0): shares of the episodes that lifted the needle, held it to the end and
  // slipped (dropped it after lifting it); see LiftOutcome in learner/stage2.h.
  double lift_rate = 0;
  double hold_rate = 0;
  double slip_rate = 0;
};

// The TD3 updates' losses since the last evaluation, which reports their means.
struct TrainStats {
  double critic_loss_sum = 0, q_sum = 0, actor_loss_sum = 0;
  int64_t critic_count = 0, actor_count = 0;
};

// The run's counters and statistics. The checkpoint writes and reads them as one list of fields
// (trainer_checkpoint.cc), all but restored_steps.
struct RunState {
  int64_t env_steps = 0;
  int64_t episodes_stored = 0;
  int64_t next_eval = 0;  // the step of the next evaluation, and of the next checkpoint
  int64_t next_checkpoint = 0;
  double update_credit = 0;  // fractional updates carried between episodes
  int64_t sim_errors = 0;
  // Steps of the episodes restored so far (which were preloaded); rebuilt by RestoreEpisode.
  int64_t restored_steps = 0;
  TrainStats stats;
  double wall_s = 0;  // wall time of earlier attempts (resumed runs), not part of determinism
  std::vector<std::pair<int64_t, double>> eval_history;  // (step, success rate) of each
  EvalResult last_eval;
  // The kernel paths (kernels::Isa()) the run's products took: (first step, path) of each, one
  // more whenever an attempt resumed on another path. Checkpointed as its own record.
  std::vector<std::pair<int64_t, std::string>> kernel_paths;
};

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_RUN_STATE_H_
