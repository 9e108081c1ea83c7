// The one code -> HTTP status table (server/http/http_error.h) and the error body it writes.
#include "server/http/http_error.h"

#include <httplib.h>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace needlerl::server {
namespace {

TEST(HttpError, EveryCodeHasAnErrorStatus) {
  for (const HttpStatusOf& row : kHttpStatuses) {
    if (row.code == ErrorCode::kOk) continue;
    EXPECT_GE(row.status, 400) << CodeName(row.code);
    EXPECT_LT(row.status, 600) << CodeName(row.code);
  }
}

TEST(HttpError, StatusesOfTheCodesRoutesAnswerWith) {
  EXPECT_EQ(HttpStatus(ErrorCode::kInvalidSpec), 400);
  EXPECT_EQ(HttpStatus(ErrorCode::kInvalidHeader), 400);
  EXPECT_EQ(HttpStatus(ErrorCode::kUnauthorized), 401);
  EXPECT_EQ(HttpStatus(ErrorCode::kNotFound), 404);
  EXPECT_EQ(HttpStatus(ErrorCode::kLeaseLost), 409);
  EXPECT_EQ(HttpStatus(ErrorCode::kBodyTooLarge), 413);
  EXPECT_EQ(HttpStatus(ErrorCode::kQueueFull), 429);
  EXPECT_EQ(HttpStatus(ErrorCode::kIoError), 500);
  EXPECT_EQ(HttpStatus(ErrorCode::kStorageError), 503);
}

TEST(HttpError, ApiErrorTakesItsStatusFromTheTable) {
  const ApiError e(ErrorCode::kInvalidParameter, "limit: must be in [1, 500]", "limit");
  EXPECT_EQ(e.status(), 400);
  EXPECT_EQ(e.error().code(), ErrorCode::kInvalidParameter);
  EXPECT_EQ(e.error().field(), "limit");
  EXPECT_STREQ(e.what(), "limit: must be in [1, 500]");
}

TEST(HttpError, SetErrorWritesTheWireShape) {
  httplib::Response res;
  SetError(res, InvalidSpecError("config.seed", "must be an integer >= 0"));
  EXPECT_EQ(res.status, 400);
  const nlohmann::json body = nlohmann::json::parse(res.body);
  EXPECT_EQ(body, nlohmann::json::parse(R"({"error": {"code": "invalid_spec",
      "message": "must be an integer >= 0", "field": "config.seed"}})"));
  httplib::Response no_field;
  SetError(no_field, 502, Status(ErrorCode::kHttpError, "HTTP status 502"));
  EXPECT_EQ(no_field.status, 502);
  EXPECT_FALSE(nlohmann::json::parse(no_field.body)["error"].contains("field"));
}

}  // namespace
}  // namespace needlerl::server
