#include "sim/world.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/kinematics.h"

namespace needlerl::sim {
namespace {

const Eigen::Isometry3d kParked = ToolDownPose(Eigen::Vector3d(-0.05, 0.05, 0.0387), kPi);

// Drops the needle from `height_m` (lowest point), tilted by tilt_rad about its arc's x axis.
void ExpectLandsAndRests(double height_m, double tilt_rad) {
  World world;
  world.PlaceArm(kParked, kJawLower);
  world.SetJawClosing(true);
  world.PlaceNeedle(0.002, -0.003, 0.4, height_m + 0.02 * std::max(0.0, std::sin(-tilt_rad)),
                    tilt_rad);
  double lowest = 1.0;
  int substeps = 0;
  for (; substeps < 960 && world.needle_awake(); ++substeps) {
    ASSERT_TRUE(world.Substep(kParked, kParked, GraspRule::kReference));
    lowest = std::min(lowest, world.NeedleMinZ());
  }
  SCOPED_TRACE(testing::Message() << "height " << height_m << " tilt " << tilt_rad);
  EXPECT_FALSE(world.needle_awake()) << "still moving after 4 s";
  EXPECT_GT(substeps, 24) << "it had to fall first";
  EXPECT_GT(lowest, -1e-4) << "went into the pad";
  EXPECT_NEAR(world.NeedleMinZ(), 0.0, 1e-4);
  const Eigen::Vector3d rest = world.NeedlePoint();
  for (int k = 0; k < 4800; ++k) ASSERT_TRUE(world.Substep(kParked, kParked, GraspRule::kReference));
  EXPECT_LT((world.NeedlePoint() - rest).norm(), 1e-4);
}

TEST(World, DroppedNeedleLandsOnThePadAndComesToRest) {
  ExpectLandsAndRests(0.005, 0.3);
  ExpectLandsAndRests(0.03, 0.3);
  ExpectLandsAndRests(0.03, -1.0);
  ExpectLandsAndRests(0.06, 0.0);
  ExpectLandsAndRests(0.06, 0.5);
  ExpectLandsAndRests(0.06, -1.4);
}

TEST(World, NeedleOffThePadLandsOnTheTable) {
  World world;
  world.PlaceArm(kParked, kJawLower);
  world.PlaceNeedle(0.09, 0.0, 0.0);  // wholly beyond the pad's +x edge (0.0505 m)
  for (int k = 0; k < 480 && world.needle_awake(); ++k) {
    ASSERT_TRUE(world.Substep(kParked, kParked, GraspRule::kReference));
  }
  EXPECT_FALSE(world.needle_awake());
  EXPECT_NEAR(world.NeedleMinZ(), -kPadSizeZ, 1e-4);
}

TEST(World, JawsOpenAndCloseWithinTheirRange) {
  World world;
  world.PlaceArm(kParked, kJawLower);
  world.PlaceNeedle(0.0, 0.0, 0.0);
  world.SetJawClosing(false);
  for (int k = 0; k < 120; ++k) ASSERT_TRUE(world.Substep(kParked, kParked, GraspRule::kReference));
  EXPECT_NEAR(world.JawAngle(), 40 * kDeg, 0.5 * kDeg);
  world.SetJawClosing(true);
  for (int k = 0; k < 120; ++k) ASSERT_TRUE(world.Substep(kParked, kParked, GraspRule::kReference));
  EXPECT_NEAR(world.JawAngle(), kJawLower, 0.5 * kDeg);
}

TEST(World, ClosedJawsPinchTheWireSymmetrically) {
  World world;
  const double yaw = kPi;  // needle yaw 0: the wire runs along x at the needle point (0, 0.02)
  world.PlaceNeedle(0.0, -0.02, 0.0);
  const Eigen::Isometry3d grip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, TipPadFloorM()), yaw);
  world.PlaceArm(grip, 40 * kDeg);
  world.SetJawClosing(true);
  for (int k = 0; k < 96; ++k) ASSERT_TRUE(world.Substep(grip, grip, GraspRule::kReference));
  EXPECT_TRUE(world.jaw_touching(0));
  EXPECT_TRUE(world.jaw_touching(1));
  // Stopped by the 1.2 mm wire, well above the closed limit.
  EXPECT_GT(world.JawAngle(), 0.05);
  EXPECT_LT(world.JawAngle(), 0.3);
  // The wire stays centred between the jaws (symmetric grip).
  EXPECT_NEAR(world.NeedlePoint().y(), 0.0, 3e-4);
}

}  // namespace
}  // namespace needlerl::sim
