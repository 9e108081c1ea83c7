// Trainer::SaveCheckpoint / LoadCheckpoint: the run's whole state except the replay buffer,
// which is rebuilt from the episode log (see trainer.h). Written as named records (version 2,
// learner/checkpoint.h); version-1 files, the same fields in a fixed order, are still read.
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

void PutHistory(const std::vector<std::pair<int64_t, double>>& history, ByteWriter& out) {
  out.Put<uint64_t>(history.size());
  for (const auto& [step, success] : history) {
    out.Put(step);
    out.Put(success);
  }
}

void GetHistory(ByteReader& in, std::vector<std::pair<int64_t, double>>& history) {
  const uint64_t evals = in.Get<uint64_t>("eval_history");
  history.clear();
  for (uint64_t i = 0; i < evals && in.ok(); ++i) {
    const int64_t step = in.Get<int64_t>("eval_history.step");
    const double success = in.Get<double>("eval_history.success");
    history.emplace_back(step, success);
  }
}

}  // namespace

std::string Trainer::SaveCheckpoint() {
  RecordWriter out;
  out.Add("spec", [&](ByteWriter& w) { w.PutString(spec_json_); });
  out.Put<uint64_t>("seed", seed_);
  out.Put<int32_t>("channel", channel_);
  out.Put("env_steps", env_steps_);
  out.Put("episodes_stored", episodes_stored_);
  out.Put("next_eval", next_eval_);
  out.Put("next_checkpoint", next_checkpoint_);
  out.Put("update_credit", update_credit_);
  out.Put("sim_errors", sim_errors_);
  out.Add("rng.episode", [&](ByteWriter& w) { PutRng(episode_rng_, w); });
  out.Add("rng.explore", [&](ByteWriter& w) { PutRng(explore_rng_, w); });
  out.Add("rng.sample", [&](ByteWriter& w) { PutRng(sample_rng_, w); });
  out.Add("rng.noise", [&](ByteWriter& w) { PutRng(noise_rng_, w); });
  out.Add("agent", [&](ByteWriter& w) { WriteAgent(agent_, w); });
  // Statistics since the last evaluation, and the evaluation history.
  out.Put("critic_loss_sum", critic_loss_sum_);
  out.Put("q_sum", q_sum_);
  out.Put("actor_loss_sum", actor_loss_sum_);
  out.Put("critic_count", critic_count_);
  out.Put("actor_count", actor_count_);
  out.Put("wall_s", wall_s_);
  out.Put("last_eval.success_rate", last_eval_.success_rate);
  out.Put("last_eval.mean_length", last_eval_.mean_length);
  out.Put("last_eval.mean_return", last_eval_.mean_return);
  out.Add("eval_history", [&](ByteWriter& w) { PutHistory(eval_history_, w); });
  if (channel_ == 1) SaveStage2(out);
  return WrapCheckpoint(out.bytes());
}

std::optional<std::string> Trainer::LoadCheckpoint(std::string_view bytes) {
  auto unwrapped = UnwrapCheckpoint(bytes);
  if (auto* error = std::get_if<std::string>(&unwrapped)) return *error;
  const CheckpointPayload& payload = std::get<CheckpointPayload>(unwrapped);
  if (payload.version == 1) return LoadCheckpointV1(payload.bytes);
  RecordReader in(payload.bytes);
  std::string spec;
  in.Read("spec", [&](ByteReader& r) { spec = r.GetString("spec"); });
  if (in.ok() && spec != spec_json_) {
    return "checkpoint: made for a different spec (" + spec + "), not this job's (" + spec_json_ +
           ")";
  }
  const uint64_t seed = in.Get<uint64_t>("seed");
  const int32_t channel = in.Get<int32_t>("channel");
  if (in.ok() && (seed != seed_ || channel != channel_)) {
    return std::string("checkpoint: seed or goal channel differs from this job's");
  }
  LoadRunState(in);
  if (channel_ == 1) LoadStage2(in);
  if (!in.ok()) return "checkpoint: " + in.error();
  return std::nullopt;
}

void Trainer::LoadRunState(RecordReader& in) {
  env_steps_ = in.Get<int64_t>("env_steps");
  episodes_stored_ = in.Get<int64_t>("episodes_stored");
  next_eval_ = in.Get<int64_t>("next_eval");
  next_checkpoint_ = in.Get<int64_t>("next_checkpoint");
  update_credit_ = in.Get<double>("update_credit");
  sim_errors_ = in.Get<int64_t>("sim_errors");
  in.Read("rng.episode", [&](ByteReader& r) { GetRng(r, episode_rng_, "rng.episode"); });
  in.Read("rng.explore", [&](ByteReader& r) { GetRng(r, explore_rng_, "rng.explore"); });
  in.Read("rng.sample", [&](ByteReader& r) { GetRng(r, sample_rng_, "rng.sample"); });
  in.Read("rng.noise", [&](ByteReader& r) { GetRng(r, noise_rng_, "rng.noise"); });
  in.Read("agent", [&](ByteReader& r) { ReadAgent(r, agent_); });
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
  in.Read("eval_history", [&](ByteReader& r) { GetHistory(r, eval_history_); });
}

// Version 1: the fields above in this fixed order, stage 2's after them (checkpoints written
// before the records; tests/learner/data holds two).
std::optional<std::string> Trainer::LoadCheckpointV1(std::string_view payload) {
  ByteReader in(payload);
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
  GetHistory(in, eval_history_);
  if (channel_ == 1) LoadStage2V1(in);
  if (in.ok() && !in.at_end()) in.Fail("checkpoint: unexpected bytes after the last field");
  if (!in.ok()) return "checkpoint: " + in.error();
  return std::nullopt;
}

}  // namespace needlerl::learner
