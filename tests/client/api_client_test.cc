// The client's connection settings and how it reads the daemon's answers (client/api_client.h);
// its requests against a real daemon are tests/e2e/client_e2e.sh's.
#include "client/api_client.h"

#include <cstdlib>
#include <fstream>

#include <gtest/gtest.h>

#include "base/exit_codes.h"
#include "tests/server/temp_dir.h"

namespace needlerl::client {
namespace {

TEST(Connection, FlagsWinOverTheEnvironment) {
  setenv("NEEDLERL_URL", "http://10.0.0.1:9000", 1);
  setenv("NEEDLERL_TOKEN", "from-the-environment", 1);
  unsetenv("NEEDLERL_TOKEN_FILE");
  Result<Connection> env = ResolveConnection("", "");
  ASSERT_TRUE(env.ok()) << env.status().ToString();
  EXPECT_EQ(env->url, "http://10.0.0.1:9000");
  EXPECT_EQ(env->token, "from-the-environment");
  server::TempDir dir("client_token");
  const std::string file = (dir.path() / "token").string();
  std::ofstream(file) << "from-the-file-0123456789\n";
  Result<Connection> flags = ResolveConnection("https://host:8443/needlerl/", file);
  ASSERT_TRUE(flags.ok()) << flags.status().ToString();
  EXPECT_EQ(flags->url, "https://host:8443/needlerl");
  EXPECT_EQ(flags->token, "from-the-file-0123456789");
  unsetenv("NEEDLERL_URL");
  unsetenv("NEEDLERL_TOKEN");
}

TEST(Connection, AnUnusableUrlOrTokenFileIsNamed) {
  Result<Connection> url = ResolveConnection("ftp://host", "");
  ASSERT_FALSE(url.ok());
  EXPECT_EQ(url.status().message(),
            "--url: must be http://HOST[:PORT][/PATH] or https://..., got 'ftp://host'");
  Result<Connection> token = ResolveConnection("", "/nonexistent/token");
  ASSERT_FALSE(token.ok());
  EXPECT_EQ(token.status().code(), ErrorCode::kIoError);
  EXPECT_NE(token.status().message().find("--token-file '/nonexistent/token'"), std::string::npos);
}

TEST(Reply, TheDaemonsErrorBodyBecomesItsStatusAndExitCode) {
  const Status conflict = StatusOfReply(
      409, R"({"error": {"code": "conflict", "message": "job 3 has already finished"}})");
  EXPECT_EQ(conflict.code(), ErrorCode::kConflict);
  EXPECT_EQ(conflict.message(), "job 3 has already finished");
  EXPECT_EQ(ExitCodeFor(conflict.code()), exit_code::kConflict);
  const Status bad = StatusOfReply(
      400, R"({"error": {"code": "invalid_spec", "message": "must be >= 0", "field": "seed"}})");
  EXPECT_EQ(bad.ToString(), "seed: must be >= 0");
  EXPECT_EQ(ExitCodeFor(bad.code()), exit_code::kDataError);
  const Status token =
      StatusOfReply(401, R"({"error": {"code": "unauthorized", "message": "no"}})");
  EXPECT_EQ(ExitCodeFor(token.code()), exit_code::kNoPermission);
  EXPECT_NE(token.message().find("--token-file"), std::string::npos);
  // Not the error shape (a proxy's page): classed by the HTTP status.
  EXPECT_EQ(StatusOfReply(502, "<html>bad gateway</html>").code(), ErrorCode::kUnavailable);
  EXPECT_EQ(StatusOfReply(404, "").code(), ErrorCode::kNotFound);
  EXPECT_TRUE(StatusOfReply(204, "").ok());
}

TEST(ExitCodes, TheTableListsEveryCodeOnceInOrder) {
  int last = -1;
  for (const ExitCodeRow& row : kExitCodes) {
    EXPECT_GT(row.code, last);
    last = row.code;
    EXPECT_NE(ExitCodeTable().find("  " + std::to_string(row.code) + " "), std::string::npos);
  }
  EXPECT_EQ(ExitCodeFor(ErrorCode::kUnavailable), exit_code::kUnavailable);
  EXPECT_EQ(ExitCodeFor(ErrorCode::kNotFound), exit_code::kNotFound);
  EXPECT_EQ(ExitCodeFor(ErrorCode::kChecksumMismatch), exit_code::kIoError);
}

}  // namespace
}  // namespace needlerl::client
