// What a run will cost before it runs: the work a normalized spec asks for (env steps, TD3
// updates, evaluation steps), and this CPU's rates for it, measured on a short calibration of the
// same trainer. The estimate is
//   seconds = preload_steps · preload_step_s + (total_steps − preload_steps) · train_step_s
//           + updates · update_s + eval_steps · eval_step_s
// on one thread (a core). A trainer's speed per step and per update depends on its stage and
// task, networks, batch, precision and variant (preload source, guidance, BC), not on how many
// steps it runs: RatesKey names that part of a spec, and one measurement serves every spec with
// the same key.
//
// eval_steps is an upper bound: every evaluation episode counted at the task's max_steps (a
// successful episode ends sooner).
//
// Thread safety: pure functions; MeasureRunRates builds its own trainer (and uses one thread).
#ifndef NEEDLERL_LEARNER_COST_MODEL_H_
#define NEEDLERL_LEARNER_COST_MODEL_H_

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace needlerl::learner {

// What a run does in all, from its normalized spec (NormalizeSpec's output).
struct RunWork {
  int64_t preload_steps = 0;  // env steps collected before learning (config.preload_steps)
  int64_t train_steps = 0;    // the rest of config.total_steps
  int64_t updates = 0;        // TD3 updates: train_steps · updates_per_step
  int64_t evaluations = 0;    // every eval_every steps, and once at the end
  int64_t eval_steps = 0;     // evaluation env steps at most (test and validation episodes)
  int64_t env_steps() const { return preload_steps + train_steps; }
};

// One thread's CPU time per unit of work for a spec's trainer, measured on this CPU (CPU time,
// not wall time: a core-hour is the same on a busy host).
struct RunRates {
  double preload_step_s = 0;  // a preload env step (its preload source acting)
  double train_step_s = 0;    // a training env step (the agent acting, exploring)
  double update_s = 0;        // a TD3 update, its HER sampling included
  double eval_step_s = 0;     // an evaluation env step (the agent acting, no noise)
  int max_steps = 0;          // the task's episode limit, as the trainer has it
  // {"preload_step_us", "train_step_us", "updates_per_s", "eval_step_us", "max_steps", "isa"}.
  nlohmann::json ToJson() const;
};

// The part of a normalized spec its rates depend on, as a string (equal keys, equal rates).
std::string RatesKey(const nlohmann::json& spec);

// The work of a normalized prior or target spec; `max_steps` is the task's episode limit
// (RunRates::max_steps).
RunWork WorkOf(const nlohmann::json& spec, int max_steps);
// The work of an evaluation of `episodes` episodes (at most max_steps each).
RunWork EvalWork(int64_t episodes, int max_steps);

// One thread's seconds for `work` at `rates`.
double CoreSeconds(const RunWork& work, const RunRates& rates);

// Measures the rates of a normalized prior or target spec: a trainer of its config (with a
// freshly made prior of the same networks when the variant needs one, its guidance weight held
// as the real run has it) collects a few preload and training episodes, its updates are timed
// for about `update_seconds` (as `needlerl bench learner` times them), and a few evaluation
// episodes, each in the calling thread's CPU time. About a second on the fast preset.
Result<RunRates> MeasureRunRates(const nlohmann::json& spec, double update_seconds = 0.4);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_COST_MODEL_H_
