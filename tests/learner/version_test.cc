#include <gtest/gtest.h>

#include "learner/version.h"

TEST(LearnerVersion, NamesEigenAndIsa) {
  EXPECT_EQ(needlerl::learner::EigenVersion().substr(0, 2), "3.");
  EXPECT_NE(needlerl::learner::VectorIsa(), "");
}
