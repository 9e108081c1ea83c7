#include "learner/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "learner/checkpoint.h"
#include "learner/kernels.h"
#include "learner/metric_names.h"
#include "learner/seeds.h"

namespace needlerl::learner {
namespace {

// config.preload_source parsed; a name that is none of its values throws std::invalid_argument
// naming the field and the values (a Config set in code: JSON is checked when it is parsed).
PreloadSource PreloadSourceOf(const Config& config) {
  const std::optional<PreloadSource> source = ParsePreloadSource(config.preload_source);
  if (!source) throw std::invalid_argument(CheckConfigField(config, "preload_source").ToString());
  return *source;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The desired goal of `channel` as the agent sees it in `o`.
std::span<const float> GoalOf(const TaskSpec& spec, const TaskObservation& o, int channel) {
  if (spec.desired_offset[channel] >= 0) {
    return std::span<const float>(o.obs).subspan(spec.desired_offset[channel], spec.goal_dim);
  }
  return std::span<const float>(o.desired[channel]).first(spec.goal_dim);
}

}  // namespace

Trainer::Trainer(std::unique_ptr<GoalTask> task, std::unique_ptr<GoalTask> eval_task,
                 const Config& config, uint64_t seed, int channel, std::string spec_json)
    : task_(std::move(task)),
      eval_task_(std::move(eval_task)),
      config_(config),
      preload_source_(PreloadSourceOf(config)),
      seed_(seed),
      channel_(channel),
      spec_json_(std::move(spec_json)),
      spec_(task_->spec()),
      future_p_(1.0 - 1.0 / (1.0 + static_cast<double>(config.her_k))),
      agent_(spec_, Td3ParamsFrom(config), seed ^ 0x1111),
      buffer_(spec_, config.buffer_capacity),
      episode_rng_(seed ^ 0x2222),
      explore_rng_(seed ^ 0x3333),
      sample_rng_(seed ^ 0x4444),
      noise_rng_(seed ^ 0x5555) {
  state_.next_eval = config.eval_every;
  state_.next_checkpoint = config.checkpoint_every;
  if (config.bc) demos_ = std::make_unique<Demonstrations>(spec_, config);
  if (channel == 1) stage2_ = std::make_unique<Stage2>(config);
}

void Trainer::SetPrior(std::unique_ptr<Td3> prior) {
  if (stage2_) stage2_->SetPrior(std::move(prior));
}

Episode Trainer::CollectEpisode(bool preloading) {
  const int od = spec_.obs_dim, ad = spec_.action_dim;
  Episode e;
  e.seed = TrainingSeed(episode_rng_.Next());
  TaskObservation o = task_->Reset(e.seed);
  e.desired = o.desired;
  e.obs.assign(o.obs.begin(), o.obs.begin() + od);
  std::array<float, kMaxActionDim> a{};
  // The run ends at total_steps exactly: its last episode is cut (truncated) there.
  const int64_t left = std::max<int64_t>(1, config_.total_steps - state_.env_steps);
  const int limit = static_cast<int>(std::min<int64_t>(spec_.max_steps, left));
  for (int t = 0; t < limit; ++t) {
    ExploreAction(preloading, o, std::span<float>(a).first(ad));
    const TaskStep step = task_->Step(std::span<const float>(a).first(ad));
    if (!step.status.ok()) return Episode{};  // length 0: discarded by the caller
    o = step.observation;
    e.actions.insert(e.actions.end(), a.begin(), a.begin() + ad);
    e.obs.insert(e.obs.end(), o.obs.begin(), o.obs.begin() + od);
    ++e.length;
    if (step.terminated || step.truncated) break;
  }
  return e;
}

void Trainer::ExploreAction(bool preloading, const TaskObservation& o, std::span<float> a) {
  const int od = spec_.obs_dim, ad = spec_.action_dim;
  const double bound = spec_.action_bound;
  // Who acts: the preload source while preloading, else the agent (no source).
  const std::optional<PreloadSource> source =
      preloading ? std::optional(preload_source_) : std::nullopt;
  const auto add_noise = [&](double sigma) {
    for (int k = 0; k < ad; ++k) {
      const double noisy = a[k] + sigma * bound * explore_rng_.Normal();
      a[k] = static_cast<float>(std::clamp(noisy, -bound, bound));
    }
  };
  // The scripted planner, with its own Gaussian noise.
  if (source == PreloadSource::kPlanner && task_->ScriptedAction(a)) {
    add_noise(config_.planner_noise);
    return;
  }
  // Explore: a uniform random action while preloading randomly or with probability random_eps,
  // else π(s) (the prior's on (obs, g1) while preloading from it) plus Gaussian noise.
  if (source == PreloadSource::kRandom || explore_rng_.Uniform() < config_.random_eps) {
    for (int k = 0; k < ad; ++k) a[k] = static_cast<float>(explore_rng_.Uniform(-bound, bound));
    return;
  }
  const std::span<const float> obs = std::span<const float>(o.obs).first(od);
  const bool by_prior =
      source == PreloadSource::kPrior && stage2_ && stage2_->PriorAct(obs, GoalOf(spec_, o, 0), a);
  if (!by_prior) agent_.Act(obs, GoalOf(spec_, o, channel_), a);
  add_noise(config_.exploration_noise);
}

// As the reference baselines: the normalizer sees each stored step's observation with the goal
// HER would train on (a future achieved goal with probability future_p).
void Trainer::UpdateNormalizer(const Episode& e) {
  const int od = spec_.obs_dim, gd = spec_.goal_dim;
  MatrixT<float> x(od + gd, e.length);
  for (int t = 0; t < e.length; ++t) {
    const float* goal = HerBuffer::DesiredGoal(spec_, e, channel_, t);
    if (sample_rng_.Uniform() < future_p_) {
      const int future = t + 1 + static_cast<int>(sample_rng_.Below(e.length - t));
      goal = HerBuffer::AchievedGoal(spec_, e, channel_, future);
    }
    std::copy(e.obs.begin() + static_cast<size_t>(t) * od,
              e.obs.begin() + static_cast<size_t>(t + 1) * od, x.col(t).data());
    std::copy(goal, goal + gd, x.col(t).data() + od);
  }
  agent_.normalizer().Update(x);
  agent_.normalizer().RecomputeStats();
}

void Trainer::SetThreads(int threads) {
  if (threads == agent_.threads()) return;
  agent_.SetThreads(threads);
  if (stage2_) stage2_->SetThreads(threads);
}

Status Trainer::TrainUpdates(int updates) {
  // Stage 2: the prior critic's guidance, its ε for this episode's updates.
  ActorLossTerm* guidance = stage2_ ? stage2_->Guidance(state_.env_steps) : nullptr;
  const int batch_size = static_cast<int>(config_.batch_size);
  TrainStats& s = state_.stats;
  for (int i = 0; i < updates; ++i) {
    // Sample (HER relabelling included; the demo batch too with BC), then update; each timed
    // for perf/.
    const auto t0 = std::chrono::steady_clock::now();
    buffer_.Sample(*task_, channel_, batch_size, future_p_, sample_rng_, batch_);
    const BehaviourCloning* bc =
        demos_ ? demos_->Sample(*task_, channel_, batch_size, future_p_, sample_rng_) : nullptr;
    const auto t1 = std::chrono::steady_clock::now();
    const UpdateStats stats = agent_.Update(batch_, noise_rng_, guidance, bc);
    const auto t2 = std::chrono::steady_clock::now();
    perf_.sample_s += std::chrono::duration<double>(t1 - t0).count();
    perf_.update_s += std::chrono::duration<double>(t2 - t1).count();
    ++perf_.updates;
    // A non-finite loss or Q ends the run: name the quantity and where.
    const auto bad = [&](const char* what, double value) -> Status {
      if (std::isfinite(value)) return Status::Ok();
      return DivergedError(std::string(what) + " is " + std::to_string(value) + " at step " +
                           std::to_string(state_.env_steps) + " (update " +
                           std::to_string(agent_.updates()) + ")");
    };
    if (Status e = bad("critic_loss", stats.critic_loss); !e.ok()) return e;
    if (Status e = bad("mean_q", stats.mean_q); !e.ok()) return e;
    if (stats.actor_updated) {
      if (Status e = bad("actor_loss", stats.actor_loss); !e.ok()) return e;
      s.actor_loss_sum += stats.actor_loss;
      ++s.actor_count;
      if (stage2_) stage2_->OnActorUpdate(stats);
    }
    s.critic_loss_sum += stats.critic_loss;
    s.q_sum += stats.mean_q;
    ++s.critic_count;
  }
  return Status::Ok();
}

TrainResult Trainer::Run(const TrainerHooks& hooks) {
  const auto start = std::chrono::steady_clock::now();
  RunState& run = state_;
  if (run.kernel_paths.empty() || run.kernel_paths.back().second != kernels::Isa()) {
    run.kernel_paths.emplace_back(run.env_steps, kernels::Isa());
  }
  PerfWindow window{start, run.env_steps, perf_};
  while (run.env_steps < config_.total_steps) {
    if (hooks.update_threads) SetThreads(hooks.update_threads());
    if (hooks.should_stop && hooks.should_stop()) {
      EmitLatestCheckpoint(hooks, start);
      return {TrainOutcome::kStopped, "stopped at step " + std::to_string(run.env_steps)};
    }
    // Collect one episode (by the preload source while preloading) and store it.
    const bool preloading = run.env_steps < config_.preload_steps;
    const int length = CollectAndStore(preloading, hooks);
    if (length == 0) continue;
    // Update once the preload is in.
    if (!preloading) {
      if (Status diverged = UpdateAfter(length); !diverged.ok()) {
        return {TrainOutcome::kDiverged, diverged.message()};
      }
    }
    // Evaluate every eval_every steps and report.
    if (run.env_steps >= run.next_eval) {
      while (run.next_eval <= run.env_steps) run.next_eval += config_.eval_every;
      const std::vector<Metric> perf = PerfMetrics(window, start);
      EmitEvaluation(hooks);
      if (hooks.on_metrics) hooks.on_metrics(perf);
      window = {std::chrono::steady_clock::now(), run.env_steps, perf_};
    }
    if (hooks.on_progress) hooks.on_progress(run.env_steps, config_.total_steps);
    if (run.env_steps >= run.next_checkpoint) {
      while (run.next_checkpoint <= run.env_steps) run.next_checkpoint += config_.checkpoint_every;
      EmitLatestCheckpoint(hooks, start);
    }
  }
  if (run.eval_history.empty() || run.eval_history.back().first != run.env_steps) {
    EmitEvaluation(hooks);
  }
  run.wall_s += Seconds(start);
  if (hooks.on_checkpoint) hooks.on_checkpoint(run.env_steps, "final", SaveCheckpoint());
  return {TrainOutcome::kFinished, ""};
}

int Trainer::CollectAndStore(bool preloading, const TrainerHooks& hooks) {
  Episode episode = CollectEpisode(preloading);
  if (episode.length == 0) {
    ++state_.sim_errors;
    return 0;
  }
  state_.env_steps += episode.length;
  ++state_.episodes_stored;
  UpdateNormalizer(episode);
  if (hooks.on_episode) hooks.on_episode(episode);
  const int length = episode.length;
  if (preloading && stage2_) stage2_->OnPreloadEpisode(spec_, episode);
  StoreEpisode(std::move(episode), preloading, state_.env_steps);
  return length;
}

void Trainer::StoreEpisode(Episode episode, bool preloaded, int64_t end_step) {
  if (stage2_ && !preloaded) stage2_->OnAgentEpisode(spec_, episode, end_step);
  if (preloaded && demos_) demos_->Store(episode);
  buffer_.Store(std::move(episode));
}

// Restored episodes come in the logged order; the ones that began before preload_steps steps
// had been collected were preloaded (sim errors store no episode and add no steps).
void Trainer::RestoreEpisode(Episode episode) {
  const bool preloaded = state_.restored_steps < config_.preload_steps;
  state_.restored_steps += episode.length;
  StoreEpisode(std::move(episode), preloaded, state_.restored_steps);
}

Status Trainer::UpdateAfter(int length) {
  state_.update_credit += config_.updates_per_step * length;
  const int updates = static_cast<int>(state_.update_credit);
  state_.update_credit -= updates;
  return TrainUpdates(updates);
}

std::vector<Metric> Trainer::PerfMetrics(const PerfWindow& window,
                                         std::chrono::steady_clock::time_point run_start) const {
  // Updates per second of update time (sampling included; what `needlerl bench learner`
  // measures), the time per update spent sampling, and the share of wall time in updates.
  const double window_s = std::max(Seconds(window.start), 1e-9);
  const int64_t updates = perf_.updates - window.perf.updates;
  const double sample_s = perf_.sample_s - window.perf.sample_s;
  const double busy_s = sample_s + perf_.update_s - window.perf.update_s;
  const int64_t step = state_.env_steps;
  std::vector<Metric> perf = {{step, metric::kEnvStepsPerS, (step - window.env_steps) / window_s},
                              {step, metric::kWallS, state_.wall_s + Seconds(run_start)}};
  if (updates > 0) {
    perf.push_back({step, metric::kUpdatesPerS, updates / std::max(busy_s, 1e-9)});
    perf.push_back({step, metric::kSampleUs, 1e6 * sample_s / updates});
    perf.push_back({step, metric::kUpdateShare, busy_s / window_s});
  }
  return perf;
}

void Trainer::EmitLatestCheckpoint(const TrainerHooks& hooks,
                                   std::chrono::steady_clock::time_point run_start) {
  // The checkpoint holds the wall time so far; the run adds its own once, at its end.
  const double saved = state_.wall_s;
  state_.wall_s += Seconds(run_start);
  if (hooks.on_checkpoint) hooks.on_checkpoint(state_.env_steps, "latest", SaveCheckpoint());
  state_.wall_s = saved;
}

void Trainer::EmitEvaluation(const TrainerHooks& hooks) {
  // The reported curve on the test range; beside it, validation success (what a later choice
  // of checkpoint reads; see learner/seeds.h).
  const int64_t step = state_.env_steps;
  const EvalResult& eval = state_.last_eval = Evaluate(static_cast<int>(config_.eval_episodes));
  state_.eval_history.emplace_back(step, eval.success_rate);
  if (stage2_) stage2_->OnEvaluation(eval);
  std::vector<Metric> m = {
      {step, metric::kEvalSuccessRate, eval.success_rate},
      {step, metric::kEvalEpisodeLength, eval.mean_length},
      {step, metric::kEvalReturn, eval.mean_return},
      {step, metric::kBufferSteps, static_cast<double>(buffer_.num_steps())},
      {step, metric::kSimErrors, static_cast<double>(state_.sim_errors)},
  };
  if (config_.val_episodes > 0) {
    const EvalResult val =
        EvaluateOn(SeedRange::kValidation, static_cast<int>(config_.val_episodes));
    m.push_back({step, metric::kValSuccessRate, val.success_rate});
  }
  const TrainStats& s = state_.stats;
  if (s.critic_count > 0) {
    m.push_back({step, metric::kCriticLoss, s.critic_loss_sum / s.critic_count});
    m.push_back({step, metric::kMeanQ, s.q_sum / s.critic_count});
  }
  if (s.actor_count > 0) m.push_back({step, metric::kActorLoss, s.actor_loss_sum / s.actor_count});
  if (stage2_) {
    stage2_->AddMetrics(state_, m);
    stage2_->ResetStatistics();
  }
  state_.stats = {};
  if (hooks.on_metrics) hooks.on_metrics(m);
}

EvalResult Trainer::Evaluate(int episodes, int record,
                             const std::function<void(const nlohmann::json&)>& on_record) {
  return EvaluateOn(SeedRange::kTest, episodes, record, on_record);
}

EvalResult Trainer::EvaluateOn(SeedRange range, int episodes, int record,
                               const std::function<void(const nlohmann::json&)>& on_record) {
  const int od = spec_.obs_dim, ad = spec_.action_dim;
  EvalResult r;
  std::array<float, kMaxActionDim> a{};
  for (int i = 0; i < episodes; ++i) {
    const bool recording = i < record && on_record;
    if (recording) eval_task_->StartRecording();
    TaskObservation o = eval_task_->Reset(EvaluationSeed(range, static_cast<uint64_t>(i)));
    // The needle point's height (stage 2's lift criterion).
    const int z = spec_.achieved_offset[1] + 2;
    const float rest_z = o.obs[z];
    int length = 0;
    double ret = 0;
    bool success = false;
    LiftOutcome lift;
    for (int t = 0; t < spec_.max_steps; ++t) {
      agent_.Act(std::span<const float>(o.obs).first(od), GoalOf(spec_, o, channel_), a);
      const TaskStep step = eval_task_->Step(std::span<const float>(a).first(ad));
      ++length;
      ret += step.reward;
      o = step.observation;
      success = step.success;
      lift.Observe(o.obs[z] - rest_z);
      if (!step.status.ok() || step.terminated || step.truncated) break;
    }
    if (recording) on_record(eval_task_->StopRecording());
    r.success_rate += success ? 1 : 0;
    if (stage2_) {
      r.lift_rate += lift.lifted;
      r.hold_rate += lift.held;
      r.slip_rate += lift.slipped;
    }
    r.mean_length += length;
    r.mean_return += ret;
  }
  r.success_rate /= episodes;
  r.mean_length /= episodes;
  r.mean_return /= episodes;
  r.lift_rate /= episodes;
  r.hold_rate /= episodes;
  r.slip_rate /= episodes;
  return r;
}

namespace {

// [{"from_step", "path"}, …]: the kernel paths the run took, where each began.
nlohmann::json KernelPathsJson(const RunState& run) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [step, path] : run.kernel_paths) {
    out.push_back({{"from_step", step}, {"path", path}});
  }
  return out;
}

}  // namespace

nlohmann::json Trainer::Summary() const {
  const auto& history = state_.eval_history;
  double peak = 0;
  for (const auto& [step, success] : history) peak = std::max(peak, success);
  int64_t steps_to_90 = -1;
  for (const auto& [step, success] : history) {
    if (success >= 0.9 * peak && peak > 0) {
      steps_to_90 = step;
      break;
    }
  }
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& [step, success] : history) curve.push_back({step, success});
  nlohmann::json summary = {{"peak_success", peak},
                            {"final_success", history.empty() ? 0.0 : history.back().second},
                            {"steps_to_90pct_peak", steps_to_90},
                            {"mean_episode_length", state_.last_eval.mean_length},
                            {"mean_return", state_.last_eval.mean_return},
                            {"steps", state_.env_steps},
                            {"updates", agent_.updates()},
                            {"episodes", state_.episodes_stored},
                            {"buffer_bytes_per_step", buffer_.BytesPerStep()},
                            {"wall_s", state_.wall_s},
                            {"precision", config_.precision},
                            {"kernel_path", kernels::Isa()},
                            {"kernel_paths", KernelPathsJson(state_)},
                            {"success_curve", curve}};
  if (stage2_) stage2_->AddSummary(state_, summary);
  return summary;
}

}  // namespace needlerl::learner
