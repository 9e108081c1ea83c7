#include "learner/replay.h"

#include <array>
#include <cstring>

namespace needlerl::learner {

void Batch::Resize(const TaskSpec& spec, int batch_size) {
  obs.resize(spec.obs_dim, batch_size);
  obs_next.resize(spec.obs_dim, batch_size);
  goal.resize(spec.goal_dim, batch_size);
  other_goal.resize(spec.goal_dim, batch_size);
  action.resize(spec.action_dim, batch_size);
  reward.resize(1, batch_size);
  terminated.resize(1, batch_size);
}

HerBuffer::HerBuffer(const TaskSpec& spec, int64_t capacity_steps)
    : spec_(spec), capacity_steps_(capacity_steps) {}

void HerBuffer::Store(Episode episode) {
  while (!episodes_.empty() && num_steps_ + episode.length > capacity_steps_) {
    num_steps_ -= episodes_.front().length;
    episodes_.pop_front();
  }
  num_steps_ += episode.length;
  ++total_stored_;
  episodes_.push_back(std::move(episode));
}

double HerBuffer::BytesPerStep() const {
  if (num_steps_ == 0) return 0;
  double bytes = 0;
  for (const Episode& e : episodes_) {
    bytes += sizeof(float) * (e.obs.size() + e.actions.size() + kNumChannels * spec_.goal_dim);
  }
  return bytes / static_cast<double>(num_steps_);
}

const float* HerBuffer::DesiredGoal(const TaskSpec& spec, const Episode& episode, int channel,
                                    int t) {
  const int offset = spec.desired_offset[channel];
  if (offset < 0) return episode.desired[channel].data();
  return episode.obs.data() + static_cast<size_t>(t) * spec.obs_dim + offset;
}

const float* HerBuffer::AchievedGoal(const TaskSpec& spec, const Episode& episode, int channel,
                                     int t) {
  return episode.obs.data() + static_cast<size_t>(t) * spec.obs_dim + spec.achieved_offset[channel];
}

void HerBuffer::Sample(const GoalTask& task, int channel, int batch_size, double future_p, Rng& rng,
                       Batch& batch) const {
  batch.Resize(spec_, batch_size);
  batch.relabelled = 0;
  const int od = spec_.obs_dim, gd = spec_.goal_dim, ad = spec_.action_dim;
  const int other = 1 - channel;
  for (int j = 0; j < batch_size; ++j) {
    // One episode uniformly, one step t uniformly in it.
    const Episode& e = episodes_[rng.Below(episodes_.size())];
    const int t = static_cast<int>(rng.Below(e.length));
    const float* goal = DesiredGoal(spec_, e, channel, t);
    // With probability future_p, the achieved goal at a future step t' ∈ (t, T].
    if (rng.Uniform() < future_p) {
      const int future = t + 1 + static_cast<int>(rng.Below(e.length - t));
      goal = AchievedGoal(spec_, e, channel, future);
      ++batch.relabelled;
    }
    std::memcpy(batch.obs.col(j).data(), e.obs.data() + static_cast<size_t>(t) * od,
                sizeof(float) * od);
    std::memcpy(batch.obs_next.col(j).data(), e.obs.data() + static_cast<size_t>(t + 1) * od,
                sizeof(float) * od);
    std::memcpy(batch.action.col(j).data(), e.actions.data() + static_cast<size_t>(t) * ad,
                sizeof(float) * ad);
    std::memcpy(batch.goal.col(j).data(), goal, sizeof(float) * gd);
    std::memcpy(batch.other_goal.col(j).data(), DesiredGoal(spec_, e, other, t),
                sizeof(float) * gd);
    // Reward and termination of (s_t, a_t, s_{t+1}) for this goal, by the task's pure test.
    const std::span<const float> achieved_next(AchievedGoal(spec_, e, channel, t + 1), gd);
    const bool success = task.IsSuccess(channel, achieved_next, std::span<const float>(goal, gd));
    batch.reward(0, j) = success ? 0.0f : -1.0f;
    batch.terminated(0, j) = success && spec_.success_terminates ? 1.0f : 0.0f;
  }
}

namespace {

constexpr uint32_t kRecordMagic = 0x4e45504c;  // "NEPL"

template <typename T>
void Put(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

template <typename T>
bool Get(std::string_view data, size_t& offset, T& value) {
  if (offset + sizeof(T) > data.size()) return false;
  std::memcpy(&value, data.data() + offset, sizeof(T));
  offset += sizeof(T);
  return true;
}

}  // namespace

uint32_t Crc32(std::string_view data, uint32_t crc) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (unsigned char byte : data) crc = table[(crc ^ byte) & 0xff] ^ (crc >> 8);
  return ~crc;
}

// Record: magic u32, payload size u32, payload, crc32(payload) u32. Payload: seed u64, length
// i32, obs count u32, action count u32, goal floats (kNumChannels · kMaxGoalDim), obs, actions.
void AppendEpisodeRecord(const Episode& episode, std::string& out) {
  std::string payload;
  Put(payload, episode.seed);
  Put(payload, static_cast<int32_t>(episode.length));
  Put(payload, static_cast<uint32_t>(episode.obs.size()));
  Put(payload, static_cast<uint32_t>(episode.actions.size()));
  for (const Goal& g : episode.desired)
    payload.append(reinterpret_cast<const char*>(g.data()), sizeof(Goal));
  payload.append(reinterpret_cast<const char*>(episode.obs.data()),
                 sizeof(float) * episode.obs.size());
  payload.append(reinterpret_cast<const char*>(episode.actions.data()),
                 sizeof(float) * episode.actions.size());
  Put(out, kRecordMagic);
  Put(out, static_cast<uint32_t>(payload.size()));
  out += payload;
  Put(out, Crc32(payload));
}

std::optional<Episode> ParseEpisodeRecord(std::string_view data, size_t& offset) {
  size_t at = offset;
  uint32_t magic = 0, size = 0, crc = 0;
  if (!Get(data, at, magic) || magic != kRecordMagic || !Get(data, at, size)) return std::nullopt;
  if (at + size + sizeof(uint32_t) > data.size()) return std::nullopt;
  const std::string_view payload = data.substr(at, size);
  at += size;
  Get(data, at, crc);
  if (crc != Crc32(payload)) return std::nullopt;

  Episode e;
  size_t p = 0;
  int32_t length = 0;
  uint32_t n_obs = 0, n_act = 0;
  Get(payload, p, e.seed);
  Get(payload, p, length);
  Get(payload, p, n_obs);
  Get(payload, p, n_act);
  const size_t expected = p + sizeof(Goal) * kNumChannels + sizeof(float) * (n_obs + n_act);
  if (length <= 0 || expected != payload.size()) return std::nullopt;
  e.length = length;
  for (Goal& g : e.desired) Get(payload, p, g);
  e.obs.resize(n_obs);
  e.actions.resize(n_act);
  std::memcpy(e.obs.data(), payload.data() + p, sizeof(float) * n_obs);
  p += sizeof(float) * n_obs;
  std::memcpy(e.actions.data(), payload.data() + p, sizeof(float) * n_act);
  offset = at;
  return e;
}

}  // namespace needlerl::learner
