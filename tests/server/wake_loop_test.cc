// server::WakeLoop: a Wake during a pass ends the sleep after it, a pass that found work is
// followed at once, and RequestStop ends the loop. The period is an hour throughout, so a test
// whose loop slept it out would hit ctest's timeout instead of passing.
#include "server/common/wake_loop.h"

#include <chrono>

#include <gtest/gtest.h>

namespace needlerl::server {
namespace {

constexpr std::chrono::milliseconds kHour = std::chrono::hours(1);

TEST(WakeLoop, AWakeDuringAPassEndsTheSleepAfterIt) {
  WakeLoop loop;
  int passes = 0;
  loop.Run(kHour, [&] {
    if (++passes == 1) loop.Wake();  // before the sleep begins: it must not be lost
    if (passes == 2) loop.RequestStop();
    return false;
  });
  EXPECT_EQ(passes, 2);
}

TEST(WakeLoop, APassThatFoundWorkIsFollowedAtOnce) {
  WakeLoop loop;
  int passes = 0;
  loop.Run(kHour, [&] {
    if (++passes == 3) loop.RequestStop();
    return true;
  });
  EXPECT_EQ(passes, 3);
}

TEST(WakeLoop, AStoppedLoopRunsNoPass) {
  WakeLoop loop;
  loop.RequestStop();
  int passes = 0;
  loop.Run(kHour, [&] {
    ++passes;
    return false;
  });
  EXPECT_EQ(passes, 0);
  EXPECT_TRUE(loop.stopping());
}

}  // namespace
}  // namespace needlerl::server
