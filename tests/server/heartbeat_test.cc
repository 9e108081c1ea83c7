// server::Heartbeat: it beats until stopped, Stop wakes it at once (a test that waited out the
// hour-long period would hit ctest's timeout), and no beat follows Stop.
#include "server/common/heartbeat.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

namespace needlerl::server {
namespace {

TEST(Heartbeat, BeatsUntilStoppedAndNeverAfter) {
  std::atomic<int> beats = 0;
  Heartbeat heartbeat(std::chrono::milliseconds(1), [&] { ++beats; });
  while (beats.load() < 3) std::this_thread::yield();
  heartbeat.Stop();
  const int at_stop = beats.load();
  heartbeat.Stop();                                            // a second Stop is harmless
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // room for a stray beat to show
  EXPECT_EQ(beats.load(), at_stop);
}

TEST(Heartbeat, StopWakesALongPeriodWithoutABeat) {
  std::atomic<int> beats = 0;
  {
    Heartbeat heartbeat(std::chrono::hours(1), [&] { ++beats; });
  }  // the destructor stops it
  EXPECT_EQ(beats.load(), 0);
}

}  // namespace
}  // namespace needlerl::server
