// Trainer::SaveCheckpoint / LoadCheckpoint: the run's whole state except the replay buffer,
// which is rebuilt from the episode log (see trainer.h). Written as named records
// (learner/checkpoint.h).
//
// The records: spec, seed and goal channel; the RunState's fields, the generators and the agent;
// then, for stage 2, Stage2's; then the kernel paths.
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

// The RunState's checkpointed fields (all but restored_steps), each as field(tag, value);
// `models()` writes or reads the generators and the agent, between the counters and the
// statistics (the order records are written in).
template <typename Run, typename Field, typename Models>
void RunStateFields(Run& run, Field&& field, Models&& models) {
  field("env_steps", run.env_steps);
  field("episodes_stored", run.episodes_stored);
  field("next_eval", run.next_eval);
  field("next_checkpoint", run.next_checkpoint);
  field("update_credit", run.update_credit);
  field("sim_errors", run.sim_errors);
  models();
  // Statistics since the last evaluation, and the evaluation history.
  field("critic_loss_sum", run.stats.critic_loss_sum);
  field("q_sum", run.stats.q_sum);
  field("actor_loss_sum", run.stats.actor_loss_sum);
  field("critic_count", run.stats.critic_count);
  field("actor_count", run.stats.actor_count);
  field("wall_s", run.wall_s);
  field("last_eval.success_rate", run.last_eval.success_rate);
  field("last_eval.mean_length", run.last_eval.mean_length);
  field("last_eval.mean_return", run.last_eval.mean_return);
  field("eval_history", run.eval_history);
}

}  // namespace

std::array<std::pair<const char*, Rng*>, 4> Trainer::Generators() {
  return {{{"rng.episode", &episode_rng_},
           {"rng.explore", &explore_rng_},
           {"rng.sample", &sample_rng_},
           {"rng.noise", &noise_rng_}}};
}

std::string Trainer::SaveCheckpoint() {
  RecordWriter out;
  out.Add("spec", [&](ByteWriter& w) { w.PutString(spec_json_); });
  out.Put<uint64_t>("seed", seed_);
  out.Put<int32_t>("channel", channel_);
  RunStateFields(std::as_const(state_), FieldWriter{out}, [&] {
    for (auto [tag, rng] : Generators()) out.Add(tag, [&](ByteWriter& w) { PutRng(*rng, w); });
    out.Add("agent", [&](ByteWriter& w) { WriteAgent(agent_, w); });
  });
  if (stage2_) stage2_->Save(state_, out);
  out.Add("kernel_paths", [&](ByteWriter& w) {
    w.Put<uint32_t>(static_cast<uint32_t>(state_.kernel_paths.size()));
    for (const auto& [step, path] : state_.kernel_paths) {
      w.Put<int64_t>(step);
      w.PutString(path);
    }
  });
  return WrapCheckpoint(out.bytes());
}

void Trainer::ReadState(RecordReader& in) {
  state_.last_eval = EvalResult{};
  RunStateFields(state_, FieldReader{in}, [&] {
    for (auto [tag, rng] : Generators()) {
      in.Read(tag, [&](ByteReader& r) { GetRng(r, *rng, tag); });
    }
    in.Read("agent", [&](ByteReader& r) { ReadAgent(r, agent_); });
  });
  if (stage2_) stage2_->Read(in, state_);
  // The kernel paths, in files written since the record exists; else unknown (empty).
  state_.kernel_paths.clear();
  if (!in.Has("kernel_paths")) return;
  in.Read("kernel_paths", [&](ByteReader& r) {
    const uint32_t count = r.Get<uint32_t>("kernel_paths");
    for (uint32_t i = 0; i < count && r.ok(); ++i) {
      const int64_t step = r.Get<int64_t>("kernel_paths step");
      state_.kernel_paths.emplace_back(step, r.GetString("kernel_paths path"));
    }
  });
}

// The spec, seed and goal channel first, then the rest of the state.
Status Trainer::ReadCheckpoint(RecordReader& in) {
  std::string spec;
  in.Read("spec", [&](ByteReader& r) { spec = r.GetString("spec"); });
  if (in.ok() && spec != spec_json_) {
    return InvalidArgumentError("checkpoint: made for a different spec (" + spec +
                                "), not this job's (" + spec_json_ + ")");
  }
  const uint64_t seed = in.Get<uint64_t>("seed");
  const int32_t channel = in.Get<int32_t>("channel");
  if (in.ok() && (seed != seed_ || channel != channel_)) {
    return InvalidArgumentError("checkpoint: seed or goal channel differs from this job's");
  }
  ReadState(in);
  return Status::Ok();
}

Status Trainer::LoadCheckpoint(std::string_view bytes) {
  const Result<CheckpointPayload> unwrapped = UnwrapCheckpoint(bytes);
  if (!unwrapped.ok()) return unwrapped.status();
  RecordReader in(unwrapped->bytes);
  if (Status mismatch = ReadCheckpoint(in); !mismatch.ok()) return mismatch;
  return in.status().WithMessagePrefix("checkpoint: ");
}

}  // namespace needlerl::learner
