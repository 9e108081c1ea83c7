// The checkpoint container and the byte-level reader and writer used to fill it.
//
// File layout: magic "NRLCKPT1" (8 bytes), format version (u32), payload size (u64), payload,
// CRC-32 of the payload (u32).
//
// Payload (version 2): a sequence of named records, each a tag and its bytes (RecordWriter /
// RecordReader): a reader takes the records it knows by name, skips unknown ones (a newer
// writer's additions) and names a missing one it needs, so adding state to a checkpoint does not
// break older files or older readers. The spec JSON is the record "spec". Every array carries
// its length, so loading into a network of another shape is a clear error, not a silent misread.
// Version 1 (the first format, its fields positional) is refused with an error naming it.
//
// The readers are decoders over one buffer: the first failure is kept as their status() (an
// invalid_argument error naming the field), and every read after it is a no-op returning a
// zero value, so that a caller reads a whole record and checks once.
//
// Thread safety: plain values.
#ifndef NEEDLERL_LEARNER_CHECKPOINT_H_
#define NEEDLERL_LEARNER_CHECKPOINT_H_

#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "base/status.h"
#include "learner/mlp.h"
#include "learner/td3.h"

namespace needlerl::learner {

inline constexpr uint32_t kCheckpointVersion = 2;  // the version written and the only one read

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

// Reads what a ByteWriter wrote. The first failure is kept in status(); later reads are no-ops.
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
  // The next n bytes, as a view into the input.
  std::string_view Take(uint64_t n, std::string_view what);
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
  bool ok() const { return status_.ok(); }
  // OK, or the first failure: an invalid_argument error whose message names the field.
  const Status& status() const { return status_; }
  bool at_end() const { return offset_ == bytes_.size(); }
  // Keeps `message` as the failure, unless one is kept already.
  void Fail(std::string message) {
    if (status_.ok()) status_ = InvalidArgumentError(std::move(message));
  }

 private:
  bool Need(size_t n, std::string_view what);
  std::string_view bytes_;
  size_t offset_ = 0;
  Status status_;
};

// A record payload: tag and bytes per record, in the order added.
class RecordWriter {
 public:
  // One record named `tag` holding what `fill(ByteWriter&)` writes.
  template <typename Fill>
  void Add(std::string_view tag, Fill&& fill) {
    ByteWriter record;
    fill(record);
    out_.PutString(tag);
    out_.PutString(record.bytes());
  }
  template <typename T>
  void Put(std::string_view tag, const T& value) {
    Add(tag, [&](ByteWriter& w) { w.Put(value); });
  }
  const std::string& bytes() const { return out_.bytes(); }

 private:
  ByteWriter out_;
};

// Reads a RecordWriter's payload by tag. The first failure (a malformed or repeated record, a
// missing one, a record not read exactly to its end) is kept in status(); later reads are no-ops.
class RecordReader {
 public:
  explicit RecordReader(std::string_view payload);
  bool Has(std::string_view tag) const;
  // Calls read(ByteReader&) over the record's bytes; a missing record is an error naming it.
  template <typename ReadFn>
  void Read(std::string_view tag, ReadFn&& read) {
    std::optional<std::string_view> bytes = Find(tag);
    if (!bytes) return;
    ByteReader in(*bytes);
    read(in);
    Check(in, tag);
  }
  template <typename T>
  T Get(std::string_view tag) {
    T value{};
    Read(tag, [&](ByteReader& in) { value = in.Get<T>(tag); });
    return value;
  }
  bool ok() const { return status_.ok(); }
  // OK, or the first failure: an invalid_argument error whose message names the record.
  const Status& status() const { return status_; }
  // Keeps `message` as the failure, unless one is kept already.
  void Fail(std::string message) {
    if (status_.ok()) status_ = InvalidArgumentError(std::move(message));
  }

 private:
  std::optional<std::string_view> Find(std::string_view tag);
  void Check(const ByteReader& in, std::string_view tag);
  std::vector<std::pair<std::string, std::string_view>> records_;
  Status status_;
};

// A series of a run's history, one entry per evaluation: (step, value) pairs or values, written
// as their count and then the entries. Get replaces `series`; `what` names it in errors.
using StepSeries = std::vector<std::pair<int64_t, double>>;
void PutSeries(const StepSeries& series, ByteWriter& out);
void GetSeries(ByteReader& in, std::string_view what, StepSeries& series);
void PutSeries(const std::vector<double>& series, ByteWriter& out);
void GetSeries(ByteReader& in, std::string_view what, std::vector<double>& series);

// Visitors of a state's list of fields (a function calling field(tag, value) on each), so that
// writing and reading name every field once: FieldWriter adds each as a record; FieldReader
// reads each record back. A value is a number or a series.
struct FieldWriter {
  RecordWriter& out;
  template <typename T>
  void operator()(std::string_view tag, const T& value) const {
    if constexpr (std::is_arithmetic_v<T>) {
      out.Put(tag, value);
    } else {
      out.Add(tag, [&](ByteWriter& w) { PutSeries(value, w); });
    }
  }
};
struct FieldReader {
  RecordReader& in;
  template <typename T>
  void operator()(std::string_view tag, T& value) const {
    if constexpr (std::is_arithmetic_v<T>) {
      value = in.Get<T>(tag);
    } else {
      in.Read(tag, [&](ByteReader& r) { GetSeries(r, tag, value); });
    }
  }
};

// Frames `payload` as a checkpoint file of the current version.
std::string WrapCheckpoint(std::string_view payload);

struct CheckpointPayload {
  uint32_t version;  // kCheckpointVersion
  std::string_view bytes;
};
// Checks magic, version, size and checksum; returns the payload or an invalid_argument error
// naming the problem (a version other than kCheckpointVersion is named, with the one read).
Result<CheckpointPayload> UnwrapCheckpoint(std::string_view bytes);
// The spec JSON text a checkpoint file was written for, or an io_error naming the problem.
Result<std::string> ReadCheckpointSpec(std::string_view bytes);

// The agent's part of the payload: networks, targets, optimizer states, normalizer, counter.
void WriteAgent(Td3& agent, ByteWriter& out);
void ReadAgent(ByteReader& in, Td3& agent);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_CHECKPOINT_H_
