// Trainer::SaveCheckpoint / LoadCheckpoint: the run's whole state except the replay buffer,
// which is rebuilt from the episode log (see trainer.h).
#include "learner/checkpoint.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

void PutRng(const Rng& rng, ByteWriter& out) {
  for (uint64_t word : rng.state()) out.Put(word);
}

void GetRng(ByteReader& in, Rng& rng, const char* what) {
  std::array<uint64_t, 4> state{};
  for (uint64_t& word : state) word = in.Get<uint64_t>(what);
  rng.set_state(state);
}

}  // namespace

std::string Trainer::SaveCheckpoint() {
  ByteWriter out;
  out.PutString(spec_json_);
  out.Put<uint64_t>(seed_);
  out.Put<int32_t>(channel_);
  // Counters.
  out.Put(env_steps_);
  out.Put(episodes_stored_);
  out.Put(next_eval_);
  out.Put(next_checkpoint_);
  out.Put(update_credit_);
  out.Put(sim_errors_);
  // Generators.
  PutRng(episode_rng_, out);
  PutRng(explore_rng_, out);
  PutRng(sample_rng_, out);
  PutRng(noise_rng_, out);
  // Networks, targets, optimizers, normalizer.
  WriteAgent(agent_, out);
  // Statistics since the last evaluation, and the evaluation history.
  out.Put(critic_loss_sum_);
  out.Put(q_sum_);
  out.Put(actor_loss_sum_);
  out.Put(critic_count_);
  out.Put(actor_count_);
  out.Put(wall_s_);
  out.Put(last_eval_.success_rate);
  out.Put(last_eval_.mean_length);
  out.Put(last_eval_.mean_return);
  out.Put<uint64_t>(eval_history_.size());
  for (const auto& [step, success] : eval_history_) {
    out.Put(step);
    out.Put(success);
  }
  // Stage 2 only (stage-1 checkpoints keep their layout).
  if (channel_ == 1) SaveStage2(out);
  return WrapCheckpoint(out.bytes());
}

std::optional<std::string> Trainer::LoadCheckpoint(std::string_view bytes) {
  auto unwrapped = UnwrapCheckpoint(bytes);
  if (auto* error = std::get_if<std::string>(&unwrapped)) return *error;
  ByteReader in(std::get<std::string_view>(unwrapped));
  const std::string spec = in.GetString("spec");
  if (in.ok() && spec != spec_json_) {
    return "checkpoint: made for a different spec (" + spec + "), not this job's (" + spec_json_ +
           ")";
  }
  const uint64_t seed = in.Get<uint64_t>("seed");
  const int32_t channel = in.Get<int32_t>("channel");
  if (in.ok() && (seed != seed_ || channel != channel_)) {
    return std::string("checkpoint: seed or goal channel differs from this job's");
  }
  env_steps_ = in.Get<int64_t>("env_steps");
  episodes_stored_ = in.Get<int64_t>("episodes_stored");
  next_eval_ = in.Get<int64_t>("next_eval");
  next_checkpoint_ = in.Get<int64_t>("next_checkpoint");
  update_credit_ = in.Get<double>("update_credit");
  sim_errors_ = in.Get<int64_t>("sim_errors");
  GetRng(in, episode_rng_, "episode_rng");
  GetRng(in, explore_rng_, "explore_rng");
  GetRng(in, sample_rng_, "sample_rng");
  GetRng(in, noise_rng_, "noise_rng");
  ReadAgent(in, agent_);
  critic_loss_sum_ = in.Get<double>("critic_loss_sum");
  q_sum_ = in.Get<double>("q_sum");
  actor_loss_sum_ = in.Get<double>("actor_loss_sum");
  critic_count_ = in.Get<int64_t>("critic_count");
  actor_count_ = in.Get<int64_t>("actor_count");
  wall_s_ = in.Get<double>("wall_s");
  last_eval_ = EvalResult{};
  last_eval_.success_rate = in.Get<double>("last_eval.success_rate");
  last_eval_.mean_length = in.Get<double>("last_eval.mean_length");
  last_eval_.mean_return = in.Get<double>("last_eval.mean_return");
  const uint64_t evals = in.Get<uint64_t>("eval_history");
  eval_history_.clear();
  for (uint64_t i = 0; i < evals && in.ok(); ++i) {
    const int64_t step = in.Get<int64_t>("eval_history.step");
    const double success = in.Get<double>("eval_history.success");
    eval_history_.emplace_back(step, success);
  }
  if (channel_ == 1) LoadStage2(in);
  if (in.ok() && !in.at_end()) in.Fail("checkpoint: unexpected bytes after the last field");
  if (!in.ok()) return "checkpoint: " + in.error();
  return std::nullopt;
}

}  // namespace needlerl::learner
