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

// A part of the state that is one record in version 2 and inline in version 1.
template <typename Fn>
void ReadPart(ByteReader& in, std::string_view, Fn&& read) {
  read(in);
}
template <typename Fn>
void ReadPart(RecordReader& in, std::string_view tag, Fn&& read) {
  in.Read(tag, read);
}

// Both versions hold the same fields, in this order in version 1, by these names in version 2.
template <typename In>
void Trainer::ReadState(In& in) {
  env_steps_ = in.template Get<int64_t>("env_steps");
  episodes_stored_ = in.template Get<int64_t>("episodes_stored");
  next_eval_ = in.template Get<int64_t>("next_eval");
  next_checkpoint_ = in.template Get<int64_t>("next_checkpoint");
  update_credit_ = in.template Get<double>("update_credit");
  sim_errors_ = in.template Get<int64_t>("sim_errors");
  for (auto [tag, rng] : {std::pair<const char*, Rng*>{"rng.episode", &episode_rng_},
                          {"rng.explore", &explore_rng_},
                          {"rng.sample", &sample_rng_},
                          {"rng.noise", &noise_rng_}}) {
    ReadPart(in, tag, [&](ByteReader& r) { GetRng(r, *rng, tag); });
  }
  ReadPart(in, "agent", [&](ByteReader& r) { ReadAgent(r, agent_); });
  critic_loss_sum_ = in.template Get<double>("critic_loss_sum");
  q_sum_ = in.template Get<double>("q_sum");
  actor_loss_sum_ = in.template Get<double>("actor_loss_sum");
  critic_count_ = in.template Get<int64_t>("critic_count");
  actor_count_ = in.template Get<int64_t>("actor_count");
  wall_s_ = in.template Get<double>("wall_s");
  last_eval_ = EvalResult{};
  last_eval_.success_rate = in.template Get<double>("last_eval.success_rate");
  last_eval_.mean_length = in.template Get<double>("last_eval.mean_length");
  last_eval_.mean_return = in.template Get<double>("last_eval.mean_return");
  ReadPart(in, "eval_history", [&](ByteReader& r) { GetHistory(r, eval_history_); });
  if (channel_ != 1) return;
  preload_episodes_ = in.template Get<int64_t>("stage2.preload_episodes");
  preload_lifted_ = in.template Get<int64_t>("stage2.preload_lifted");
  prior_q_sum_ = in.template Get<double>("stage2.prior_q_sum");
  bc_loss_sum_ = in.template Get<double>("stage2.bc_loss_sum");
  q_filter_sum_ = in.template Get<double>("stage2.q_filter_sum");
  last_eval_.lift_rate = in.template Get<double>("stage2.last_eval.lift_rate");
  ReadPart(in, "stage2.lift_history", [&](ByteReader& r) { GetLiftHistory(r); });
}

// The spec, seed and goal channel first (both versions), then the rest of the state.
template <typename In>
std::optional<std::string> Trainer::ReadCheckpoint(In& in) {
  std::string spec;
  ReadPart(in, "spec", [&](ByteReader& r) { spec = r.GetString("spec"); });
  if (in.ok() && spec != spec_json_) {
    return "checkpoint: made for a different spec (" + spec + "), not this job's (" + spec_json_ +
           ")";
  }
  const uint64_t seed = in.template Get<uint64_t>("seed");
  const int32_t channel = in.template Get<int32_t>("channel");
  if (in.ok() && (seed != seed_ || channel != channel_)) {
    return std::string("checkpoint: seed or goal channel differs from this job's");
  }
  ReadState(in);
  return std::nullopt;
}

std::optional<std::string> Trainer::LoadCheckpoint(std::string_view bytes) {
  auto unwrapped = UnwrapCheckpoint(bytes);
  if (auto* error = std::get_if<std::string>(&unwrapped)) return *error;
  const CheckpointPayload& payload = std::get<CheckpointPayload>(unwrapped);
  std::optional<std::string> mismatch;
  std::string error;
  if (payload.version == 1) {  // positional: every byte must be read
    ByteReader in(payload.bytes);
    mismatch = ReadCheckpoint(in);
    if (!mismatch && in.ok() && !in.at_end()) in.Fail("unexpected bytes after the last field");
    error = in.error();
  } else {
    RecordReader in(payload.bytes);
    mismatch = ReadCheckpoint(in);
    error = in.error();
  }
  if (mismatch) return mismatch;
  if (!error.empty()) return "checkpoint: " + error;
  return std::nullopt;
}

void Trainer::GetLiftHistory(ByteReader& in) {
  const uint64_t n = in.Get<uint64_t>("lift_history");
  lift_history_.clear();
  for (uint64_t i = 0; i < n && in.ok(); ++i) lift_history_.push_back(in.Get<double>("lift"));
}

}  // namespace needlerl::learner
