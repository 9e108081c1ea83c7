// Status and Result (base/status.h), and the error-code table.
#include "base/status.h"

#include <gtest/gtest.h>

#include <memory>
#include <set>
#include <stdexcept>
#include <string>

namespace needlerl {
namespace {

TEST(Status, DefaultIsOk) {
  const Status s;
  EXPECT_TRUE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kOk);
  EXPECT_EQ(s.code_name(), "ok");
  EXPECT_EQ(s, Status::Ok());
  EXPECT_EQ(s.ToString(), "ok");
}

TEST(Status, AnErrorHasCodeMessageAndField) {
  const Status s = InvalidSpecError("config.batch_size", "must be an integer in [1, 65536]");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kInvalidSpec);
  EXPECT_EQ(s.code_name(), "invalid_spec");
  EXPECT_EQ(s.field(), "config.batch_size");
  EXPECT_EQ(s.message(), "must be an integer in [1, 65536]");
  EXPECT_EQ(s.ToString(), "config.batch_size: must be an integer in [1, 65536]");
  EXPECT_EQ(IoError("disk full").ToString(), "disk full");
}

TEST(Status, PrefixesFieldAndMessage) {
  const Status s = InvalidSpecError("seed", "must be >= 0");
  EXPECT_EQ(s.WithFieldPrefix("prior.").field(), "prior.seed");
  EXPECT_EQ(s.WithMessagePrefix("spec: ").message(), "spec: must be >= 0");
  EXPECT_TRUE(Status::Ok().WithFieldPrefix("x.").ok());
  EXPECT_TRUE(Status::Ok().WithMessagePrefix("x: ").ok());
}

TEST(Status, FactoriesHaveTheirCodes) {
  EXPECT_EQ(InvalidArgumentError("m").code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(IoError("m").code(), ErrorCode::kIoError);
  EXPECT_EQ(NotFoundError("m").code(), ErrorCode::kNotFound);
  EXPECT_EQ(ConflictError("m").code(), ErrorCode::kConflict);
  EXPECT_EQ(DivergedError("m").code(), ErrorCode::kDiverged);
  EXPECT_EQ(InternalError("m").code(), ErrorCode::kInternal);
}

TEST(ErrorCodes, NamesAreUniqueSnakeCaseAndRoundTrip) {
  std::set<std::string_view> names;
  for (const ErrorCodeName& entry : kErrorCodes) {
    EXPECT_TRUE(names.insert(entry.name).second) << entry.name;
    EXPECT_EQ(entry.name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_"), std::string::npos)
        << entry.name;
    EXPECT_EQ(CodeName(entry.code), entry.name);
    EXPECT_EQ(CodeFromName(entry.name), entry.code);
  }
  EXPECT_EQ(CodeFromName("no_such_code"), std::nullopt);
  static_assert(CodeName(ErrorCode::kLeaseLost) == "lease_lost");
  static_assert(CodeFromName("invalid_spec") == ErrorCode::kInvalidSpec);
}

TEST(Result, HoldsAValue) {
  Result<std::string> r = std::string("token");
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r.status().ok());
  EXPECT_EQ(r.value(), "token");
  EXPECT_EQ(*r, "token");
  EXPECT_EQ(r->size(), 5u);
  EXPECT_EQ(r.value_or("other"), "token");
  const std::string moved = std::move(r).value();
  EXPECT_EQ(moved, "token");
}

TEST(Result, HoldsAnError) {
  const Result<int> r = NotFoundError("no job 7");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kNotFound);
  EXPECT_EQ(r.status().message(), "no job 7");
  EXPECT_THROW((void)r.value(), std::logic_error);  // a bug, not an expected failure
  EXPECT_EQ(r.value_or(3), 3);
}

TEST(Result, AnOkStatusIsNotAValue) {
  const Result<int> r = Status::Ok();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kInternal);
}

TEST(Result, HoldsMoveOnlyValues) {
  Result<std::unique_ptr<int>> r = std::make_unique<int>(3);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(**r, 3);
  std::unique_ptr<int> p = std::move(r).value();
  EXPECT_EQ(*p, 3);
}

}  // namespace
}  // namespace needlerl
