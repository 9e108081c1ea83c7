// The checkpoint container and the byte-level reader and writer used to fill it.
//
// File layout: magic "NRLCKPT1" (8 bytes), format version (u32), payload size (u64), payload,
// CRC-32 of the payload (u32). The payload is written field by field by the trainer (spec JSON,
// networks, targets, optimizer states, normalizer, RNG states, counters); every array carries its
// length, so loading into a network of another shape is a clear error, not a silent misread.
//
// Thread safety: plain values.
#ifndef NEEDLERL_LEARNER_CHECKPOINT_H_
#define NEEDLERL_LEARNER_CHECKPOINT_H_

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <variant>

#include "learner/mlp.h"
#include "learner/td3.h"

namespace needlerl::learner {

inline constexpr uint32_t kCheckpointVersion = 1;

class ByteWriter {
 public:
  template <typename T>
  void Put(const T& value) {
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutString(std::string_view s);
  template <typename S>
  void PutVector(const VectorT<S>& v) {
    Put<uint64_t>(v.size());
    bytes_.append(reinterpret_cast<const char*>(v.data()), sizeof(S) * v.size());
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// Reads what a ByteWriter wrote. The first failure is kept in error(); later reads are no-ops.
class ByteReader {
 public:
  explicit ByteReader(std::string_view bytes) : bytes_(bytes) {}
  template <typename T>
  T Get(std::string_view what) {
    T value{};
    if (Need(sizeof(T), what)) {
      std::memcpy(&value, bytes_.data() + offset_, sizeof(T));
      offset_ += sizeof(T);
    }
    return value;
  }
  std::string GetString(std::string_view what);
  // Reads a vector into `v`, which must already have the expected size.
  template <typename S>
  void GetVector(VectorT<S>& v, std::string_view what) {
    const uint64_t n = Get<uint64_t>(what);
    if (!ok()) return;
    if (n != static_cast<uint64_t>(v.size())) {
      Fail(std::string(what) + ": expected " + std::to_string(v.size()) + " values, got " +
           std::to_string(n) + " (network shape differs)");
      return;
    }
    if (Need(sizeof(S) * n, what)) {
      std::memcpy(v.data(), bytes_.data() + offset_, sizeof(S) * n);
      offset_ += sizeof(S) * n;
    }
  }
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  bool at_end() const { return offset_ == bytes_.size(); }
  void Fail(std::string message) {
    if (error_.empty()) error_ = std::move(message);
  }

 private:
  bool Need(size_t n, std::string_view what);
  std::string_view bytes_;
  size_t offset_ = 0;
  std::string error_;
};

// Frames `payload` as a checkpoint file.
std::string WrapCheckpoint(std::string_view payload);
// Checks magic, version, size and checksum; returns the payload or an error naming the problem.
std::variant<std::string_view, std::string> UnwrapCheckpoint(std::string_view bytes);

// The agent's part of the payload: networks, targets, optimizer states, normalizer, counter.
void WriteAgent(Td3& agent, ByteWriter& out);
void ReadAgent(ByteReader& in, Td3& agent);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_CHECKPOINT_H_
