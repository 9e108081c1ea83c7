#include "sim/world.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "sim/kinematics.h"

namespace needlerl::sim {
namespace {

const Eigen::Isometry3d kParked = ToolDownPose(Eigen::Vector3d(-0.05, 0.05, 0.0387), kPi);

// Drops the needle from `height_m` (lowest point), tilted by tilt_rad about its arc's x axis.
void ExpectLandsAndRests(double height_m, double tilt_rad) {
  World world(GraspMode::kAssisted);
  world.PlaceArm(kParked, kJawLower);
  world.SetJawClosing(true);
  world.PlaceNeedle(0.002, -0.003, 0.4, height_m + 0.02 * std::max(0.0, std::sin(-tilt_rad)),
                    tilt_rad);
  double lowest = 1.0;
  int substeps = 0;
  for (; substeps < 960 && world.needle_awake(); ++substeps) {
    ASSERT_TRUE(world.Substep(kParked, kParked));
    lowest = std::min(lowest, world.NeedleMinZ());
  }
  SCOPED_TRACE(testing::Message() << "height " << height_m << " tilt " << tilt_rad);
  EXPECT_FALSE(world.needle_awake()) << "still moving after 4 s";
  EXPECT_GT(substeps, 24) << "it had to fall first";
  EXPECT_GT(lowest, -1e-4) << "went into the pad";
  EXPECT_NEAR(world.NeedleMinZ(), 0.0, 1e-4);
  const Eigen::Vector3d rest = world.NeedlePoint();
  for (int k = 0; k < 4800; ++k) ASSERT_TRUE(world.Substep(kParked, kParked));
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
  World world(GraspMode::kAssisted);
  world.PlaceArm(kParked, kJawLower);
  world.PlaceNeedle(0.09, 0.0, 0.0);  // wholly beyond the pad's +x edge (0.0505 m)
  for (int k = 0; k < 480 && world.needle_awake(); ++k) {
    ASSERT_TRUE(world.Substep(kParked, kParked));
  }
  EXPECT_FALSE(world.needle_awake());
  EXPECT_NEAR(world.NeedleMinZ(), -kPadSizeZ, 1e-4);
}

TEST(World, JawsOpenAndCloseWithinTheirRange) {
  World world(GraspMode::kAssisted);
  world.PlaceArm(kParked, kJawLower);
  world.PlaceNeedle(0.0, 0.0, 0.0);
  world.SetJawClosing(false);
  for (int k = 0; k < 120; ++k) ASSERT_TRUE(world.Substep(kParked, kParked));
  EXPECT_NEAR(world.JawAngle(), 40 * kDeg, 0.5 * kDeg);
  world.SetJawClosing(true);
  for (int k = 0; k < 120; ++k) ASSERT_TRUE(world.Substep(kParked, kParked));
  EXPECT_NEAR(world.JawAngle(), kJawLower, 0.5 * kDeg);
}

TEST(World, ClosedJawsPinchTheWireSymmetrically) {
  World world(GraspMode::kAssisted);
  const double yaw = kPi;  // needle yaw 0: the wire runs along x at the needle point (0, 0.02)
  world.PlaceNeedle(0.0, -0.02, 0.0);
  const Eigen::Isometry3d grip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, TipPadFloorM()), yaw);
  world.PlaceArm(grip, 40 * kDeg);
  world.SetJawClosing(true);
  for (int k = 0; k < 96; ++k) ASSERT_TRUE(world.Substep(grip, grip));
  EXPECT_TRUE(world.jaw_touching(0));
  EXPECT_TRUE(world.jaw_touching(1));
  // Stopped by the 1.2 mm wire, well above the closed limit.
  EXPECT_GT(world.JawAngle(), 0.05);
  EXPECT_LT(world.JawAngle(), 0.3);
  // The wire stays centred between the jaws (symmetric grip).
  EXPECT_NEAR(world.NeedlePoint().y(), 0.0, 3e-4);
}

// The hold-force bound (sim.md, "Grasping") on every simulation path: the full solver, carrying
// the bound needle clear of the pad (no solver) and holding it near the pad (solver without the
// jaws). Each test checks through the world's substep counters that it took the path it names.
enum class Path { kFull, kCarry, kHeld };

const char* PathName(Path p) {
  return p == Path::kFull ? "full" : p == Path::kCarry ? "carry" : "held";
}

// Moves the tip by `delta` over `substeps` substeps.
Eigen::Isometry3d MoveTip(World& world, Eigen::Isometry3d tip, const Eigen::Vector3d& delta,
                          int substeps) {
  for (int k = 0; k < substeps; ++k) {
    Eigen::Isometry3d to = tip;
    to.translation() += delta / substeps;
    EXPECT_TRUE(world.Substep(tip, to));
    tip = to;
  }
  return tip;
}

// Closes the jaws on the needle point of a needle lying on the pad and lifts the tip at 24 mm/s
// until the reference's rule binds it (its point 5 mm up, the needle tilted, its ends still on
// the pad). Returns the tip pose.
Eigen::Isometry3d BindNeedle(World& world) {
  world.PlaceNeedle(0.0, -0.02, 0.0);  // the wire runs along x at the needle point (0, 0)
  Eigen::Isometry3d tip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, TipPadFloorM()), kPi);
  world.PlaceArm(tip, 40 * kDeg);
  world.SetJawClosing(false);
  for (int k = 0; k < 48; ++k) EXPECT_TRUE(world.Substep(tip, tip));
  world.MarkNeedleRest();
  world.SetJawClosing(true);
  for (int k = 0; k < 48; ++k) EXPECT_TRUE(world.Substep(tip, tip));
  // Env steps of one substep each: the reference's rule is judged around every step.
  for (int k = 0; k < 100 && !world.grasp_joint_active(); ++k) {
    world.BeginGraspStep();
    tip = MoveTip(world, tip, Eigen::Vector3d(0.0, 0.0, 1e-4), 1);
    world.EndGraspStep();
  }
  EXPECT_TRUE(world.grasp_joint_active());
  EXPECT_EQ(world.grasp_binds(), 1);
  EXPECT_LT(world.NeedleMinZ(), kCarryClearanceM);  // near the pad
  return tip;
}

// Substeps of each kind since `before`.
World::SubstepCounts Since(const World& world, const World::SubstepCounts& before) {
  const World::SubstepCounts& now = world.substep_counts();
  return {now.free - before.free, now.dynamic - before.dynamic, now.carry - before.carry,
          now.held - before.held};
}

void ExpectOnlyPath(const World::SubstepCounts& c, Path path) {
  EXPECT_EQ(c.free, 0);
  EXPECT_EQ(c.dynamic > 0, path == Path::kFull);
  EXPECT_EQ(c.carry > 0, path == Path::kCarry);
  EXPECT_EQ(c.held > 0, path == Path::kHeld);
}

TEST(WorldGrasp, BoundNeedleYankedPastTheBoundComesLoose) {
  // A 2 cm jump of the wrist in one substep (4.8 m/s) needs ~12 N to take the needle along; the
  // gentle moves before it (24 mm/s) stay far below the 2 N bound and keep it bound.
  for (Path path : {Path::kFull, Path::kCarry, Path::kHeld}) {
    SCOPED_TRACE(PathName(path));
    World world(GraspMode::kAssisted);
    world.set_shortcuts_for_testing(path != Path::kFull);
    Eigen::Isometry3d tip = BindNeedle(world);
    if (path != Path::kHeld) {
      // Clear of the pad: the tip at 2 cm, then 1 cm sideways.
      tip = MoveTip(world, tip, Eigen::Vector3d(0.0, 0.0, 0.02 - tip.translation().z()), 150);
      tip = MoveTip(world, tip, Eigen::Vector3d(0.01, 0.0, 0.0), 100);
      ASSERT_TRUE(world.grasp_joint_active());
      EXPECT_GT(world.NeedleMinZ(), kCarryClearanceM + 0.001);
    }
    EXPECT_EQ(world.grasp_binds(), 1);
    const World::SubstepCounts before = world.substep_counts();
    const Eigen::Vector3d yank =
        path == Path::kHeld ? Eigen::Vector3d(0.0, 0.0, 0.02) : Eigen::Vector3d(0.0, 0.02, 0.0);
    tip = MoveTip(world, tip, yank, 1);
    ExpectOnlyPath(Since(world, before), path);
    EXPECT_FALSE(world.grasp_joint_active());
    // Loose, the needle is under the full solver again (whether the still-closing jaws then hold
    // it by friction, and the reference's rule binds it again, is the physics' to decide).
    const World::SubstepCounts loose = world.substep_counts();
    ASSERT_TRUE(world.Substep(tip, tip));
    EXPECT_EQ(Since(world, loose).dynamic, 1);
  }
}

TEST(WorldGrasp, BoundNeedlePushedIntoThePadComesLoose) {
  // Bound with its ends on the pad, the needle is pushed into the pad as the tip goes back down
  // (to the tip's floor, at 24 mm/s): the pad's reaction on it passes the bound.
  for (Path path : {Path::kFull, Path::kHeld}) {
    SCOPED_TRACE(PathName(path));
    World world(GraspMode::kAssisted);
    world.set_shortcuts_for_testing(path != Path::kFull);
    Eigen::Isometry3d tip = BindNeedle(world);
    // Held still, it stays bound: only the push breaks it.
    tip = MoveTip(world, tip, Eigen::Vector3d::Zero(), 48);
    ASSERT_TRUE(world.grasp_joint_active());
    const World::SubstepCounts before = world.substep_counts();
    int substeps = 0;
    for (; substeps < 100 && world.grasp_joint_active(); ++substeps) {
      tip = MoveTip(world, tip, Eigen::Vector3d(0.0, 0.0, -1e-4), 1);
    }
    ExpectOnlyPath(Since(world, before), path);
    EXPECT_FALSE(world.grasp_joint_active());
    EXPECT_GT(tip.translation().z(), TipPadFloorM()) << "came loose before the tip's floor";
    EXPECT_GT(world.NeedleMinZ(), -2e-4);
    std::printf("%s: loose after %d substeps down\n", PathName(path), substeps);
  }
}

TEST(WorldGrasp, ClearOfThePadTheCarryPathTakesOverFromTheHeldOne) {
  // Lifted, the bound needle leaves the held path for the carry path, and stays bound.
  World world(GraspMode::kAssisted);
  Eigen::Isometry3d tip = BindNeedle(world);
  const World::SubstepCounts before = world.substep_counts();
  tip = MoveTip(world, tip, Eigen::Vector3d(0.0, 0.0, 0.02), 200);
  const World::SubstepCounts c = Since(world, before);
  EXPECT_GT(c.held, 0);
  EXPECT_GT(c.carry, 100);
  EXPECT_EQ(c.dynamic + c.free, 0);
  EXPECT_TRUE(world.grasp_joint_active());
}

// The friction grasp (GraspMode::kFriction) is contacts alone: the jaws' bounded squeeze and the
// wire's friction (mu = 1) hold the needle's weight under a gentle lift, and a yank whose
// acceleration needs more than the friction can give leaves the needle behind.
TEST(WorldFriction, PinchedNeedleLiftsGentlyAndSlipsWhenYanked) {
  World world(GraspMode::kFriction);
  world.PlaceNeedle(0.0, -0.02, 0.0);  // the wire runs along x at the needle point (0, 0)
  Eigen::Isometry3d tip = ToolDownPose(Eigen::Vector3d(0.0, 0.0, TipPadFloorM()), kPi);
  world.PlaceArm(tip, 40 * kDeg);
  const auto move = [&](const Eigen::Vector3d& delta, int substeps) {
    for (int k = 0; k < substeps; ++k) {
      Eigen::Isometry3d to = tip;
      to.translation() += delta / substeps;
      ASSERT_TRUE(world.Substep(tip, to));
      tip = to;
    }
  };
  world.SetJawClosing(false);
  move(Eigen::Vector3d::Zero(), 48);
  const double rest_z = world.NeedlePoint().z();
  world.SetJawClosing(true);
  move(Eigen::Vector3d::Zero(), 48);
  move(Eigen::Vector3d(0.0, 0.0, 0.02), 200);  // 2 cm at 24 mm/s
  EXPECT_GT(world.NeedlePoint().z() - rest_z, 0.018) << "lifted with the tip";
  EXPECT_TRUE(world.jaw_touching(0) && world.jaw_touching(1));
  EXPECT_FALSE(world.grasp_joint_active());
  EXPECT_LT((world.NeedlePoint() - tip.translation()).norm(), 0.003);
  // 2 cm sideways in one substep: 4.8 m/s, which needs ~12 N where the grip gives < 1 N.
  move(Eigen::Vector3d(0.0, 0.02, 0.0), 1);
  move(Eigen::Vector3d::Zero(), 48);
  EXPECT_GT((world.NeedlePoint() - tip.translation()).norm(), 0.01) << "left behind";
  EXPECT_EQ(world.grasp_binds(), 0);
}

}  // namespace
}  // namespace needlerl::sim
