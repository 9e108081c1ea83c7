#include <gtest/gtest.h>

#include "sim/env.h"

TEST(SimVersion, ReportsOdeVersion) {
  EXPECT_FALSE(needlerl::sim::OdeVersion().empty());
  EXPECT_EQ(needlerl::sim::OdeVersion().substr(0, 2), "0.");
}
