#include "learner/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "learner/checkpoint.h"
#include "learner/metric_names.h"
#include "learner/seeds.h"

namespace needlerl::learner {
namespace {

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
      preload_source_(ParsePreloadSource(config.preload_source).value_or(PreloadSource::kRandom)),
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
      noise_rng_(seed ^ 0x5555),
      next_eval_(config.eval_every),
      next_checkpoint_(config.checkpoint_every) {
  // BC's demo buffer holds the preloaded episodes (all of them).
  if (config.bc) {
    demo_ = std::make_unique<HerBuffer>(spec_, config.preload_steps + spec_.max_steps);
    bc_ = {.demo = &demo_batch_, .lambda = config.bc_lambda, .q_filter = config.q_filter};
  }
}

Episode Trainer::CollectEpisode(bool preloading) {
  const int od = spec_.obs_dim, ad = spec_.action_dim;
  Episode e;
  e.seed = TrainingSeed(episode_rng_.Next());
  TaskObservation o = task_->Reset(e.seed);
  e.desired = o.desired;
  e.obs.assign(o.obs.begin(), o.obs.begin() + od);
  std::array<float, kMaxActionDim> a{};
  for (int t = 0; t < spec_.max_steps; ++t) {
    ExploreAction(preloading, o, std::span<float>(a).first(ad));
    const TaskStep step = task_->Step(std::span<const float>(a).first(ad));
    if (step.error) return Episode{};  // length 0: discarded by the caller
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
  if (source == PreloadSource::kPrior && prior_) {
    prior_->Act(obs, GoalOf(spec_, o, 0), a);
  } else {
    agent_.Act(obs, GoalOf(spec_, o, channel_), a);
  }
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
  if (prior_) {
    prior_->SetThreads(threads);
    prior_->critic(0).set_threads(prior_->threads());  // used only outside the critic jobs
  }
}

std::optional<std::string> Trainer::TrainUpdates(int updates) {
  // Stage 2: ε for this episode's updates (0 without guidance: the prior critic is then only
  // evaluated, for train/prior_q).
  if (guidance_) guidance_->set_epsilon(config_.prior_guidance ? Epsilon() : 0.0);
  const int batch_size = static_cast<int>(config_.batch_size);
  for (int i = 0; i < updates; ++i) {
    // Sample (HER relabelling included), then update; each timed for perf/.
    const auto t0 = std::chrono::steady_clock::now();
    buffer_.Sample(*task_, channel_, batch_size, future_p_, sample_rng_, batch_);
    const bool bc = demo_ && demo_->num_episodes() > 0;
    if (bc) demo_->Sample(*task_, channel_, batch_size, future_p_, sample_rng_, demo_batch_);
    const auto t1 = std::chrono::steady_clock::now();
    const UpdateStats stats =
        agent_.Update(batch_, noise_rng_, guidance_.get(), bc ? &bc_ : nullptr);
    const auto t2 = std::chrono::steady_clock::now();
    perf_.sample_s += std::chrono::duration<double>(t1 - t0).count();
    perf_.update_s += std::chrono::duration<double>(t2 - t1).count();
    ++perf_.updates;
    // A non-finite loss or Q ends the run: name the quantity and where.
    const auto bad = [&](const char* what, double value) -> std::optional<std::string> {
      if (std::isfinite(value)) return std::nullopt;
      return std::string(what) + " is " + std::to_string(value) + " at step " +
             std::to_string(env_steps_) + " (update " + std::to_string(agent_.updates()) + ")";
    };
    if (auto e = bad("critic_loss", stats.critic_loss)) return e;
    if (auto e = bad("mean_q", stats.mean_q)) return e;
    if (stats.actor_updated) {
      if (auto e = bad("actor_loss", stats.actor_loss)) return e;
      actor_loss_sum_ += stats.actor_loss;
      ++actor_count_;
      if (guidance_) prior_q_sum_ += guidance_->last_mean_q();
      bc_loss_sum_ += stats.bc_loss;
      q_filter_sum_ += stats.q_filter_kept;
    }
    critic_loss_sum_ += stats.critic_loss;
    q_sum_ += stats.mean_q;
    ++critic_count_;
  }
  return std::nullopt;
}

TrainResult Trainer::Run(const TrainerHooks& hooks) {
  const auto start = std::chrono::steady_clock::now();
  PerfWindow window{start, env_steps_, perf_};
  while (env_steps_ < config_.total_steps) {
    if (hooks.update_threads) SetThreads(hooks.update_threads());
    if (hooks.should_stop && hooks.should_stop()) {
      EmitLatestCheckpoint(hooks, start);
      return {TrainOutcome::kStopped, "stopped at step " + std::to_string(env_steps_)};
    }
    // Collect one episode (by the preload source while preloading) and store it.
    const bool preloading = env_steps_ < config_.preload_steps;
    const int length = CollectAndStore(preloading, hooks);
    if (length == 0) continue;
    // Update once the preload is in.
    if (!preloading) {
      if (auto diverged = UpdateAfter(length)) return {TrainOutcome::kDiverged, *diverged};
    }
    // Evaluate every eval_every steps and report.
    if (env_steps_ >= next_eval_) {
      while (next_eval_ <= env_steps_) next_eval_ += config_.eval_every;
      const std::vector<Metric> perf = PerfMetrics(window, start);
      EmitEvaluation(hooks);
      if (hooks.on_metrics) hooks.on_metrics(perf);
      window = {std::chrono::steady_clock::now(), env_steps_, perf_};
    }
    if (hooks.on_progress) hooks.on_progress(env_steps_, config_.total_steps);
    if (env_steps_ >= next_checkpoint_) {
      while (next_checkpoint_ <= env_steps_) next_checkpoint_ += config_.checkpoint_every;
      EmitLatestCheckpoint(hooks, start);
    }
  }
  if (eval_history_.empty() || eval_history_.back().first != env_steps_) EmitEvaluation(hooks);
  wall_s_ += Seconds(start);
  if (hooks.on_checkpoint) hooks.on_checkpoint(env_steps_, "final", SaveCheckpoint());
  return {TrainOutcome::kFinished, ""};
}

int Trainer::CollectAndStore(bool preloading, const TrainerHooks& hooks) {
  Episode episode = CollectEpisode(preloading);
  if (episode.length == 0) {
    ++sim_errors_;
    return 0;
  }
  env_steps_ += episode.length;
  ++episodes_stored_;
  UpdateNormalizer(episode);
  if (hooks.on_episode) hooks.on_episode(episode);
  const int length = episode.length;
  if (preloading && channel_ == 1) {
    ++preload_episodes_;
    preload_lifted_ += NeedleLifted(spec_, episode);
  }
  StoreEpisode(std::move(episode), preloading, env_steps_);
  return length;
}

std::optional<std::string> Trainer::UpdateAfter(int length) {
  update_credit_ += config_.updates_per_step * length;
  const int updates = static_cast<int>(update_credit_);
  update_credit_ -= updates;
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
  std::vector<Metric> perf = {
      {env_steps_, metric::kEnvStepsPerS, (env_steps_ - window.env_steps) / window_s},
      {env_steps_, metric::kWallS, wall_s_ + Seconds(run_start)}};
  if (updates > 0) {
    perf.push_back({env_steps_, metric::kUpdatesPerS, updates / std::max(busy_s, 1e-9)});
    perf.push_back({env_steps_, metric::kSampleUs, 1e6 * sample_s / updates});
    perf.push_back({env_steps_, metric::kUpdateShare, busy_s / window_s});
  }
  return perf;
}

void Trainer::EmitLatestCheckpoint(const TrainerHooks& hooks,
                                   std::chrono::steady_clock::time_point run_start) {
  // The checkpoint holds the wall time so far; the run adds its own once, at its end.
  const double saved = wall_s_;
  wall_s_ += Seconds(run_start);
  if (hooks.on_checkpoint) hooks.on_checkpoint(env_steps_, "latest", SaveCheckpoint());
  wall_s_ = saved;
}

void Trainer::EmitEvaluation(const TrainerHooks& hooks) {
  // The reported curve on the test range; beside it, validation success (what a later choice
  // of checkpoint reads; see learner/seeds.h).
  last_eval_ = Evaluate(static_cast<int>(config_.eval_episodes));
  eval_history_.emplace_back(env_steps_, last_eval_.success_rate);
  if (channel_ == 1) lift_history_.push_back(last_eval_.lift_rate);
  std::vector<Metric> m = {
      {env_steps_, metric::kEvalSuccessRate, last_eval_.success_rate},
      {env_steps_, metric::kEvalEpisodeLength, last_eval_.mean_length},
      {env_steps_, metric::kEvalReturn, last_eval_.mean_return},
      {env_steps_, metric::kBufferSteps, static_cast<double>(buffer_.num_steps())},
      {env_steps_, metric::kSimErrors, static_cast<double>(sim_errors_)},
  };
  if (config_.val_episodes > 0) {
    const EvalResult val =
        EvaluateOn(SeedRange::kValidation, static_cast<int>(config_.val_episodes));
    m.push_back({env_steps_, metric::kValSuccessRate, val.success_rate});
  }
  if (critic_count_ > 0) {
    m.push_back({env_steps_, metric::kCriticLoss, critic_loss_sum_ / critic_count_});
    m.push_back({env_steps_, metric::kMeanQ, q_sum_ / critic_count_});
  }
  if (actor_count_ > 0) {
    m.push_back({env_steps_, metric::kActorLoss, actor_loss_sum_ / actor_count_});
  }
  if (channel_ == 1) AddStage2Metrics(m);
  critic_loss_sum_ = q_sum_ = actor_loss_sum_ = 0;
  prior_q_sum_ = bc_loss_sum_ = q_filter_sum_ = 0;
  critic_count_ = actor_count_ = 0;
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
    bool success = false, lifted = false;
    for (int t = 0; t < spec_.max_steps; ++t) {
      agent_.Act(std::span<const float>(o.obs).first(od), GoalOf(spec_, o, channel_), a);
      const TaskStep step = eval_task_->Step(std::span<const float>(a).first(ad));
      ++length;
      ret += step.reward;
      o = step.observation;
      success = step.success;
      lifted |= o.obs[z] - rest_z >= kLiftM;
      if (step.error || step.terminated || step.truncated) break;
    }
    if (recording) on_record(eval_task_->StopRecording());
    r.success_rate += success ? 1 : 0;
    r.lift_rate += channel_ == 1 && lifted ? 1 : 0;
    r.mean_length += length;
    r.mean_return += ret;
  }
  r.success_rate /= episodes;
  r.mean_length /= episodes;
  r.mean_return /= episodes;
  r.lift_rate /= episodes;
  return r;
}

nlohmann::json Trainer::Summary() const {
  double peak = 0;
  for (const auto& [step, success] : eval_history_) peak = std::max(peak, success);
  int64_t steps_to_90 = -1;
  for (const auto& [step, success] : eval_history_) {
    if (success >= 0.9 * peak && peak > 0) {
      steps_to_90 = step;
      break;
    }
  }
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& [step, success] : eval_history_) curve.push_back({step, success});
  nlohmann::json summary = {
      {"peak_success", peak},
      {"final_success", eval_history_.empty() ? 0.0 : eval_history_.back().second},
      {"steps_to_90pct_peak", steps_to_90},
      {"mean_episode_length", last_eval_.mean_length},
      {"mean_return", last_eval_.mean_return},
      {"steps", env_steps_},
      {"updates", agent_.updates()},
      {"episodes", episodes_stored_},
      {"buffer_bytes_per_step", buffer_.BytesPerStep()},
      {"wall_s", wall_s_},
      {"success_curve", curve}};
  if (channel_ == 1) {
    double peak_lift = 0;
    for (double lift : lift_history_) peak_lift = std::max(peak_lift, lift);
    summary["final_lift_rate"] = last_eval_.lift_rate;
    summary["peak_lift_rate"] = peak_lift;
    summary["preload_lift_rate"] =
        preload_episodes_ > 0 ? static_cast<double>(preload_lifted_) / preload_episodes_ : 0.0;
    summary["preload_source"] = config_.preload_source;
  }
  return summary;
}

}  // namespace needlerl::learner
