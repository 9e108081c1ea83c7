#include <gtest/gtest.h>

#include "server/cli/commands.h"

TEST(ServerVersion, NamesLibraries) {
  EXPECT_EQ(needlerl::server::SqliteVersion().substr(0, 2), "3.");
  EXPECT_FALSE(needlerl::server::HttplibVersion().empty());
  EXPECT_EQ(needlerl::server::JsonVersion().substr(0, 2), "3.");
}
