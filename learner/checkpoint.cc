#include "learner/checkpoint.h"

#include <cstring>

#include "learner/replay.h"

namespace needlerl::learner {
namespace {

constexpr char kMagic[8] = {'N', 'R', 'L', 'C', 'K', 'P', 'T', '1'};
constexpr size_t kHeaderSize = sizeof(kMagic) + sizeof(uint32_t) + sizeof(uint64_t);

void WriteAdam(const Adam<float>& adam, ByteWriter& out) {
  out.Put<int64_t>(adam.step());
  out.PutVector(adam.m());
  out.PutVector(adam.v());
}

void ReadAdam(ByteReader& in, Adam<float>& adam, const std::string& what) {
  adam.set_step(in.Get<int64_t>(what + ".t"));
  in.GetVector(adam.m(), what + ".m");
  in.GetVector(adam.v(), what + ".v");
}

}  // namespace

void ByteWriter::PutString(std::string_view s) {
  Put<uint64_t>(s.size());
  bytes_.append(s);
}

void PutSeries(const StepSeries& series, ByteWriter& out) {
  out.Put<uint64_t>(series.size());
  for (const auto& [step, value] : series) {
    out.Put(step);
    out.Put(value);
  }
}

void GetSeries(ByteReader& in, std::string_view what, StepSeries& series) {
  const uint64_t n = in.Get<uint64_t>(what);
  series.clear();
  const std::string step_what = std::string(what) + ".step",
                    value_what = std::string(what) + ".value";
  for (uint64_t i = 0; i < n && in.ok(); ++i) {
    const int64_t step = in.Get<int64_t>(step_what);
    const double value = in.Get<double>(value_what);
    series.emplace_back(step, value);
  }
}

void PutSeries(const std::vector<double>& series, ByteWriter& out) {
  out.Put<uint64_t>(series.size());
  for (double value : series) out.Put(value);
}

void GetSeries(ByteReader& in, std::string_view what, std::vector<double>& series) {
  const uint64_t n = in.Get<uint64_t>(what);
  series.clear();
  const std::string value_what = std::string(what) + ".value";
  for (uint64_t i = 0; i < n && in.ok(); ++i) series.push_back(in.Get<double>(value_what));
}

std::string ByteReader::GetString(std::string_view what) {
  const uint64_t n = Get<uint64_t>(what);
  if (!ok()) return {};
  return std::string(Take(n, what));
}

std::string_view ByteReader::Take(uint64_t n, std::string_view what) {
  if (!Need(n, what)) return {};
  const std::string_view s = bytes_.substr(offset_, n);
  offset_ += n;
  return s;
}

bool ByteReader::Need(size_t n, std::string_view what) {
  if (!ok()) return false;
  if (bytes_.size() - offset_ < n) {
    Fail(std::string(what) + ": checkpoint ends early (truncated)");
    return false;
  }
  return true;
}

std::string WrapCheckpoint(std::string_view payload) {
  std::string out(kMagic, sizeof(kMagic));
  const uint32_t version = kCheckpointVersion;
  const uint64_t size = payload.size();
  out.append(reinterpret_cast<const char*>(&version), sizeof(version));
  out.append(reinterpret_cast<const char*>(&size), sizeof(size));
  out.append(payload);
  const uint32_t crc = Crc32(payload);
  out.append(reinterpret_cast<const char*>(&crc), sizeof(crc));
  return out;
}

Result<CheckpointPayload> UnwrapCheckpoint(std::string_view bytes) {
  if (bytes.size() < kHeaderSize || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return InvalidArgumentError("checkpoint: not a needlerl checkpoint (bad magic)");
  }
  uint32_t version = 0;
  uint64_t size = 0;
  std::memcpy(&version, bytes.data() + sizeof(kMagic), sizeof(version));
  std::memcpy(&size, bytes.data() + sizeof(kMagic) + sizeof(version), sizeof(size));
  if (version == 1) {
    return InvalidArgumentError(
        "checkpoint: format version 1 (the first, positional format) is no longer read; this "
        "build reads version " +
        std::to_string(kCheckpointVersion) + " only");
  }
  if (version != kCheckpointVersion) {
    return InvalidArgumentError("checkpoint: format version " + std::to_string(version) +
                                " is not supported (this build reads version " +
                                std::to_string(kCheckpointVersion) + ")");
  }
  if (bytes.size() != kHeaderSize + size + sizeof(uint32_t)) {
    return InvalidArgumentError(
        "checkpoint: size " + std::to_string(bytes.size()) + " bytes does not match its header (" +
        std::to_string(kHeaderSize + size + sizeof(uint32_t)) + " expected; truncated?)");
  }
  const std::string_view payload = bytes.substr(kHeaderSize, size);
  uint32_t crc = 0;
  std::memcpy(&crc, bytes.data() + kHeaderSize + size, sizeof(crc));
  if (crc != Crc32(payload)) {
    return InvalidArgumentError("checkpoint: checksum mismatch (corrupt file)");
  }
  return CheckpointPayload{version, payload};
}

Result<std::string> ReadCheckpointSpec(std::string_view bytes) {
  const Result<CheckpointPayload> unwrapped = UnwrapCheckpoint(bytes);
  if (!unwrapped.ok()) return IoError(unwrapped.status().message());
  RecordReader in(unwrapped->bytes);
  std::string spec;
  in.Read("spec", [&](ByteReader& r) { spec = r.GetString("spec"); });
  if (!in.ok()) return IoError("checkpoint: " + in.status().message());
  return spec;
}

RecordReader::RecordReader(std::string_view payload) {
  ByteReader in(payload);
  while (in.ok() && !in.at_end()) {
    std::string tag = in.GetString("record tag");
    const uint64_t n = in.Get<uint64_t>("record " + tag);
    if (!in.ok()) break;
    const std::string_view bytes = in.Take(n, "record " + tag);
    if (!in.ok()) break;
    if (Has(tag)) {
      Fail("record '" + tag + "' appears twice");
      return;
    }
    records_.emplace_back(std::move(tag), bytes);
  }
  if (!in.ok()) Fail(in.status().message());
}

bool RecordReader::Has(std::string_view tag) const {
  for (const auto& [name, bytes] : records_) {
    if (name == tag) return true;
  }
  return false;
}

std::optional<std::string_view> RecordReader::Find(std::string_view tag) {
  if (!ok()) return std::nullopt;
  for (const auto& [name, bytes] : records_) {
    if (name == tag) return bytes;
  }
  Fail("missing field '" + std::string(tag) + "'");
  return std::nullopt;
}

void RecordReader::Check(const ByteReader& in, std::string_view tag) {
  if (!in.ok()) {
    Fail(in.status().message());
  } else if (!in.at_end()) {
    Fail(std::string(tag) + ": unexpected bytes at the end of the record");
  }
}

void WriteAgent(Td3& agent, ByteWriter& out) {
  out.Put<int64_t>(agent.updates());
  out.PutVector(agent.actor().params());
  out.PutVector(agent.actor_target().params());
  for (int i = 0; i < 2; ++i) {
    out.PutVector(agent.critic(i).params());
    out.PutVector(agent.critic_target(i).params());
  }
  WriteAdam(agent.actor_adam(), out);
  WriteAdam(agent.critic_adam(0), out);
  WriteAdam(agent.critic_adam(1), out);
  Normalizer<float>& norm = agent.normalizer();
  out.Put<double>(norm.count());
  out.PutVector(norm.sum());
  out.PutVector(norm.sumsq());
}

void ReadAgent(ByteReader& in, Td3& agent) {
  agent.set_updates(in.Get<int64_t>("updates"));
  in.GetVector(agent.actor().params(), "actor");
  in.GetVector(agent.actor_target().params(), "actor_target");
  for (int i = 0; i < 2; ++i) {
    in.GetVector(agent.critic(i).params(), "critic" + std::to_string(i + 1));
    in.GetVector(agent.critic_target(i).params(), "critic" + std::to_string(i + 1) + "_target");
  }
  ReadAdam(in, agent.actor_adam(), "actor_adam");
  ReadAdam(in, agent.critic_adam(0), "critic1_adam");
  ReadAdam(in, agent.critic_adam(1), "critic2_adam");
  Normalizer<float>& norm = agent.normalizer();
  norm.set_count(in.Get<double>("normalizer.count"));
  in.GetVector(norm.sum(), "normalizer.sum");
  in.GetVector(norm.sumsq(), "normalizer.sumsq");
  if (in.ok()) norm.RecomputeStats();
}

}  // namespace needlerl::learner
