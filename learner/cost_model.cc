#include "learner/cost_model.h"

#include <time.h>

#include <algorithm>
#include <memory>
#include <optional>

#include "learner/bench.h"
#include "learner/job.h"
#include "learner/kernels.h"
#include "learner/run_spec.h"
#include "learner/trainer.h"
#include "learner/variants.h"

namespace needlerl::learner {

namespace {

using nlohmann::json;

// The calibration: preload steps at most, and training episodes (of the task's limit, guessed
// before the trainer exists) after them.
constexpr int64_t kCalibrationPreload = 600;
constexpr int kCalibrationEpisodes = 5;
constexpr int kCalibrationEvalEpisodes = 3;

// CPU seconds this thread has run: a core's time, whatever else shares the machine (a busy
// host stretches wall time, not this).
double ThreadCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

const json& ConfigOf(const json& spec) {
  static const json kEmpty = json::object();
  const auto it = spec.find("config");
  return it != spec.end() && it->is_object() ? *it : kEmpty;
}

// The run's trainer made to run briefly: its preload (at most kCalibrationPreload steps) and
// a few episodes with no updates, one evaluation episode at the end, no checkpoint.
Result<std::unique_ptr<Trainer>> CalibrationTrainer(RunSpec run, int64_t* preload) {
  Config& c = run.config;
  const int64_t guess_max = c.max_steps > 0 ? c.max_steps : int64_t{100};
  *preload = std::min<int64_t>(c.preload_steps, kCalibrationPreload);
  const int64_t total = *preload + kCalibrationEpisodes * guess_max;
  // Guidance keeps the weight it has through most of the real run (ε > 0: the prior's critic
  // backward runs), not the one a short run's decay would reach.
  c.epsilon_decay_steps = std::max<int64_t>(
      1, c.epsilon_decay_steps > 0 ? c.epsilon_decay_steps : c.total_steps - *preload);
  c.preload_steps = *preload;
  c.total_steps = total;
  c.updates_per_step = 0;
  c.eval_every = total;
  c.checkpoint_every = total;
  c.eval_episodes = 1;
  c.val_episodes = 0;
  c.buffer_capacity = std::max<int64_t>(1000, total + 1000);
  return MakeTrainer(run);
}

// A prior for a target whose variant needs one (preload from it, or its critic's guidance):
// fresh NeedleReach networks of the target's sizes (what it costs, not what it knows).
Result<std::unique_ptr<Td3>> StandInPrior(const RunSpec& target) {
  Result<RunSpec> prior = ParseRunSpec({{"stage", StageName(Stage::kPrior)},
                                        {"preset", target.preset},
                                        {"config",
                                         {{"hidden_layers", target.config.hidden_layers},
                                          {"hidden_units", target.config.hidden_units},
                                          {"precision", target.config.precision},
                                          {"total_steps", 1},
                                          {"preload_steps", 0}}}});
  if (!prior.ok()) return prior.status();
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(*prior);
  if (!made.ok()) return made.status();
  return std::make_unique<Td3>(std::move((*made)->agent()));
}

// Collection rates from a calibration run: the preload phase (until the first progress report
// at or past `preload` steps) and the training episodes after it, the last one (with the
// evaluation) left out.
struct Phases {
  double preload_s = 0, train_s = 0;
  int64_t preload_steps = 0, train_steps = 0;
};
Phases TimeCollection(Trainer& trainer, int64_t preload) {
  Phases p;
  const double start = ThreadCpuSeconds();
  std::optional<double> preload_end;
  double last_at = 0;
  int64_t last_steps = 0;
  TrainerHooks hooks;
  hooks.on_progress = [&](int64_t done, int64_t total) {
    const double at = ThreadCpuSeconds() - start;
    if (!preload_end && done >= preload) {
      preload_end = at;
      p.preload_s = at;
      p.preload_steps = done;
    } else if (preload_end && done < total) {
      last_at = at;
      last_steps = done;
    }
  };
  trainer.Run(hooks);
  if (preload_end && last_steps > p.preload_steps) {
    p.train_s = last_at - *preload_end;
    p.train_steps = last_steps - p.preload_steps;
  }
  return p;
}

}  // namespace

json RunRates::ToJson() const {
  return {{"preload_step_us", preload_step_s * 1e6},
          {"train_step_us", train_step_s * 1e6},
          {"updates_per_s", update_s > 0 ? 1.0 / update_s : 0.0},
          {"eval_step_us", eval_step_s * 1e6},
          {"max_steps", max_steps},
          {"isa", kernels::Isa()}};
}

std::string RatesKey(const json& spec) {
  const json& c = ConfigOf(spec);
  json key = {{"stage", spec.value("stage", "")}, {"task", spec.value("task", json())}};
  for (const char* field :
       {"batch_size", "hidden_layers", "hidden_units", "precision", "her_k", "policy_delay",
        "preload_source", "prior_guidance", "bc", "q_filter", "grasp", "max_steps"}) {
    key[field] = c.value(field, json());
  }
  return key.dump();
}

RunWork WorkOf(const json& spec, int max_steps) {
  const json& c = ConfigOf(spec);
  const int64_t total = c.value("total_steps", int64_t{0});
  const int64_t eval_every = std::max<int64_t>(1, c.value("eval_every", total));
  RunWork w;
  w.preload_steps = std::min(total, c.value("preload_steps", int64_t{0}));
  w.train_steps = total - w.preload_steps;
  w.updates =
      static_cast<int64_t>(static_cast<double>(w.train_steps) * c.value("updates_per_step", 0.0));
  // An evaluation at every multiple of eval_every, and one at the end when that is none.
  w.evaluations = total / eval_every + (total % eval_every != 0 ? 1 : 0);
  const int64_t episodes =
      c.value("eval_episodes", int64_t{0}) + c.value("val_episodes", int64_t{0});
  w.eval_steps = w.evaluations * episodes * max_steps;
  return w;
}

RunWork EvalWork(int64_t episodes, int max_steps) {
  RunWork w;
  w.evaluations = 1;
  w.eval_steps = episodes * max_steps;
  return w;
}

double CoreSeconds(const RunWork& work, const RunRates& rates) {
  return static_cast<double>(work.preload_steps) * rates.preload_step_s +
         static_cast<double>(work.train_steps) * rates.train_step_s +
         static_cast<double>(work.updates) * rates.update_s +
         static_cast<double>(work.eval_steps) * rates.eval_step_s;
}

Result<RunRates> MeasureRunRates(const json& spec, double update_seconds) {
  Result<RunSpec> run = ParseRunSpec(spec);
  if (!run.ok()) return run.status();
  int64_t preload = 0;
  Result<std::unique_ptr<Trainer>> made = CalibrationTrainer(*run, &preload);
  if (!made.ok()) return made.status();
  Trainer& trainer = **made;
  trainer.SetThreads(1);
  if (run->stage == Stage::kTarget &&
      (run->config.preload_source == PreloadSourceName(PreloadSource::kPrior) ||
       run->config.prior_guidance)) {
    Result<std::unique_ptr<Td3>> prior = StandInPrior(*run);
    if (!prior.ok()) return prior.status();
    trainer.SetPrior(std::move(prior).value());
  }
  const Phases phases = TimeCollection(trainer, preload);
  RunRates rates;
  rates.max_steps = trainer.agent().spec().max_steps;
  rates.train_step_s = phases.train_steps > 0 ? phases.train_s / phases.train_steps : 0;
  rates.preload_step_s =
      phases.preload_steps > 0 ? phases.preload_s / phases.preload_steps : rates.train_step_s;
  // Evaluation episodes of the untrained agent (most run to max_steps).
  const double eval_start = ThreadCpuSeconds();
  const EvalResult eval = trainer.Evaluate(kCalibrationEvalEpisodes);
  const double eval_steps = std::max(1.0, eval.mean_length * kCalibrationEvalEpisodes);
  rates.eval_step_s = (ThreadCpuSeconds() - eval_start) / eval_steps;
  // The updates as the benchmark times them (the buffer holds the calibration's episodes), in
  // this thread's CPU time (warm-up included: the same updates).
  const int64_t updates_before = trainer.perf().updates;
  const double updates_start = ThreadCpuSeconds();
  static_cast<void>(TimeUpdates(trainer, update_seconds));
  const int64_t updates = trainer.perf().updates - updates_before;
  rates.update_s = updates > 0 ? (ThreadCpuSeconds() - updates_start) / updates : 0;
  return rates;
}

}  // namespace needlerl::learner
