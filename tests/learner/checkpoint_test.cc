// The checkpoint is a versioned record of named fields: files written by an earlier build load
// and save again byte for byte, a field a newer writer adds is skipped, a missing field is an
// error naming it, and a file of the first (positional) format is refused naming its version.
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
  EXPECT_TRUE(in.ok()) << in.status().ToString();
  return out.bytes() + std::string(extra);
}

struct Fixture {
  const char* file;
  int64_t steps;
};

TEST(CheckpointFormat, FilesOfAnEarlierBuildLoadAndSaveAgainTheSame) {
  for (const Fixture& f :
       {Fixture{"v2_prior_toy_step1020.ckpt", 1020}, Fixture{"v2_target_step1000.ckpt", 1000}}) {
    SCOPED_TRACE(f.file);
    const std::string file = ReadFile(f.file);
    auto unwrapped = UnwrapCheckpoint(file);
    ASSERT_TRUE(unwrapped.ok()) << unwrapped.status().ToString();
    EXPECT_EQ(unwrapped->version, kCheckpointVersion);
    auto trainer = TrainerFor(file);
    ASSERT_TRUE(trainer);
    ASSERT_TRUE(trainer->LoadCheckpoint(file).ok());
    EXPECT_EQ(trainer->env_steps(), f.steps);
    // Saved again, the bytes are the file's; loaded into a fresh trainer, the state is the same.
    const std::string saved = trainer->SaveCheckpoint();
    EXPECT_EQ(saved, file);
    auto again = TrainerFor(saved);
    ASSERT_TRUE(again);
    ASSERT_TRUE(again->LoadCheckpoint(saved).ok());
    EXPECT_EQ(again->SaveCheckpoint(), saved);
  }
}

TEST(CheckpointFormat, AFileOfTheFirstFormatIsRefusedNamingItsVersion) {
  const std::string v1 = ReadFile("v1_prior_toy_step1020.ckpt");
  ASSERT_FALSE(v1.empty());
  const Result<CheckpointPayload> unwrapped = UnwrapCheckpoint(v1);
  ASSERT_FALSE(unwrapped.ok());
  EXPECT_EQ(unwrapped.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(unwrapped.status().message().find("format version 1"), std::string::npos)
      << unwrapped.status().message();
  EXPECT_NE(unwrapped.status().message().find("reads version 2 only"), std::string::npos)
      << unwrapped.status().message();
  // Its spec cannot be read either, and a trainer refuses it with the same error.
  EXPECT_EQ(ReadCheckpointSpec(v1).status().code(), ErrorCode::kIoError);
  auto trainer = TrainerFor(ReadFile("v2_prior_toy_step1020.ckpt"));
  ASSERT_TRUE(trainer);
  EXPECT_EQ(trainer->LoadCheckpoint(v1), unwrapped.status());
}

TEST(CheckpointFormat, AnUnknownRecordIsSkippedAndAMissingOneNamed) {
  const std::string v2 = ReadFile("v2_target_step1000.ckpt");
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
