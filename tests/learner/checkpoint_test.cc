// The checkpoint is a versioned record of named fields: files of the first (positional) format
// still load, a field a newer writer adds is skipped, and a missing field is an error naming it.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "learner/checkpoint.h"
#include "learner/job.h"
#include "learner/trainer.h"

namespace needlerl::learner {
namespace {

std::string ReadFile(const std::string& name) {
  std::ifstream in(std::string(NEEDLERL_TEST_DATA) + "/" + name, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// A trainer for the spec the checkpoint was written for.
std::unique_ptr<Trainer> TrainerFor(const std::string& checkpoint) {
  const Result<std::string> spec = ReadCheckpointSpec(checkpoint);
  if (!spec.ok()) {
    ADD_FAILURE() << spec.status().message();
    return nullptr;
  }
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(nlohmann::json::parse(*spec));
  if (!made.ok()) {
    ADD_FAILURE() << made.status().ToString();
    return nullptr;
  }
  return std::move(made).value();
}

// `payload`'s records without the one named `drop`, plus `extra` appended.
std::string Rewrite(std::string_view payload, std::string_view drop, std::string_view extra) {
  ByteReader in(payload);
  ByteWriter out;
  while (in.ok() && !in.at_end()) {
    const std::string tag = in.GetString("tag");
    const std::string bytes = in.GetString(tag);
    if (tag == drop) continue;
    out.PutString(tag);
    out.PutString(bytes);
  }
  EXPECT_TRUE(in.ok()) << in.error();
  return out.bytes() + std::string(extra);
}

struct Fixture {
  const char* file;
  int64_t steps;
};

TEST(CheckpointFormat, VersionOneFilesLoadAndWriteTheSameStateAsRecords) {
  for (const Fixture& f :
       {Fixture{"v1_prior_toy_step1020.ckpt", 1020}, Fixture{"v1_target_step1000.ckpt", 1000}}) {
    SCOPED_TRACE(f.file);
    const std::string v1 = ReadFile(f.file);
    auto unwrapped = UnwrapCheckpoint(v1);
    ASSERT_TRUE(unwrapped.ok());
    EXPECT_EQ(unwrapped->version, 1u);
    auto trainer = TrainerFor(v1);
    ASSERT_TRUE(trainer);
    ASSERT_TRUE(trainer->LoadCheckpoint(v1).ok());
    EXPECT_EQ(trainer->env_steps(), f.steps);
    // Saved again as records and loaded into a fresh trainer, the state is the same.
    const std::string v2 = trainer->SaveCheckpoint();
    EXPECT_EQ(UnwrapCheckpoint(v2)->version, kCheckpointVersion);
    auto again = TrainerFor(v2);
    ASSERT_TRUE(again);
    ASSERT_TRUE(again->LoadCheckpoint(v2).ok());
    EXPECT_EQ(again->SaveCheckpoint(), v2);
  }
}

TEST(CheckpointFormat, AnUnknownRecordIsSkippedAndAMissingOneNamed) {
  const std::string v1 = ReadFile("v1_target_step1000.ckpt");
  auto trainer = TrainerFor(v1);
  ASSERT_TRUE(trainer);
  ASSERT_TRUE(trainer->LoadCheckpoint(v1).ok());
  const std::string v2 = trainer->SaveCheckpoint();
  const std::string_view payload = UnwrapCheckpoint(v2)->bytes;

  RecordWriter newer;
  newer.Put("a_later_field", 42.0);
  const std::string with_extra = WrapCheckpoint(Rewrite(payload, "", newer.bytes()));
  auto reader = TrainerFor(with_extra);
  ASSERT_TRUE(reader);
  EXPECT_TRUE(reader->LoadCheckpoint(with_extra).ok());
  EXPECT_EQ(reader->SaveCheckpoint(), v2);

  for (const char* field : {"env_steps", "agent", "rng.sample", "stage2.lift_history"}) {
    const std::string without = WrapCheckpoint(Rewrite(payload, field, ""));
    auto fresh = TrainerFor(v2);
    ASSERT_TRUE(fresh);
    const Status error = fresh->LoadCheckpoint(without);
    ASSERT_FALSE(error.ok()) << field;
    EXPECT_NE(error.message().find(std::string("missing field '") + field + "'"), std::string::npos)
        << error.message();
  }
  // A repeated record is refused.
  RecordWriter repeated;
  repeated.Put<int64_t>("env_steps", 7);
  const std::string twice = WrapCheckpoint(Rewrite(payload, "", repeated.bytes()));
  EXPECT_NE(TrainerFor(v2)->LoadCheckpoint(twice).message().find("appears twice"),
            std::string::npos);
}

}  // namespace
}  // namespace needlerl::learner
