#include "sim/kinematics.h"

#include <cmath>

#include <gtest/gtest.h>

namespace needlerl::sim {
namespace {

// The tip workspace of sim.md.
constexpr double kXLo = -0.05, kXHi = 0.05, kYLo = -0.05, kYHi = 0.05, kZLo = -0.003, kZHi = 0.064;

TEST(Kinematics, ShaftPassesThroughRcm) {
  const Joints q = {0.2, -0.1, 0.15, 0.3, 0.1, -0.2};
  const Eigen::Isometry3d hinge = PsmHinge(q);
  // Frame 4's origin is on the shaft; the RCM, that origin and the shaft axis are collinear.
  Joints q_straight = q;
  q_straight[4] = 0.0;
  q_straight[5] = 0.0;
  const Eigen::Isometry3d tip = PsmForward(q_straight);
  const Eigen::Vector3d shaft = tip.linear().col(2);
  const Eigen::Vector3d to_tip = tip.translation() - RcmPosition();
  EXPECT_LT(to_tip.cross(shaft).norm(), 1e-12);
  EXPECT_GT(to_tip.dot(shaft), 0.0);
  EXPECT_TRUE(hinge.translation().allFinite());
}

TEST(Kinematics, InverseOfForwardOverWorkspaceGrid) {
  const std::array<double, 7> yaws = {kPi / 2,     3 * kPi / 4, kPi,        5 * kPi / 4,
                                      3 * kPi / 2, kPi / 3,     5 * kPi / 3};
  int solved = 0;
  for (double yaw : yaws) {
    for (int ix = 0; ix <= 6; ++ix) {
      for (int iy = 0; iy <= 6; ++iy) {
        for (int iz = 0; iz <= 4; ++iz) {
          const Eigen::Vector3d p(kXLo + (kXHi - kXLo) * ix / 6.0, kYLo + (kYHi - kYLo) * iy / 6.0,
                                  kZLo + (kZHi - kZLo) * iz / 4.0);
          const Eigen::Isometry3d target = ToolDownPose(p, yaw);
          const std::optional<Joints> q = PsmInverse(target, yaw - kPi);
          ASSERT_TRUE(q.has_value()) << "no solution at " << p.transpose() << " yaw " << yaw;
          EXPECT_TRUE(WithinJointLimits(*q));
          const Eigen::Isometry3d back = PsmForward(*q);
          EXPECT_LT((back.translation() - p).norm(), 1e-6) << p.transpose() << " yaw " << yaw;
          EXPECT_LT((back.linear() - target.linear()).norm(), 1e-6);
          ++solved;
        }
      }
    }
  }
  EXPECT_EQ(solved, 7 * 7 * 7 * 5);
}

TEST(Kinematics, ForwardOfInverseRecoversJoints) {
  const Joints q = {0.1, 0.2, 0.14, -0.4, 0.3, -0.25};
  const std::optional<Joints> back = PsmInverse(PsmForward(q), q[3]);
  ASSERT_TRUE(back.has_value());
  for (int i = 0; i < 6; ++i) EXPECT_NEAR((*back)[i], q[i], 1e-9) << "joint " << i + 1;
}

TEST(Kinematics, RejectsPosesOutsideJointLimits) {
  // Far beyond the insertion range.
  EXPECT_FALSE(PsmInverse(ToolDownPose(Eigen::Vector3d(0.0, 0.0, -0.2), kPi), 0.0).has_value());
  // Tool down right under the RCM plane needs a wrist bent past 80 degrees.
  EXPECT_FALSE(PsmInverse(ToolDownPose(Eigen::Vector3d(0.25, -0.1, 0.16), kPi), 0.0).has_value());
  Joints q = {0, 0, 0.1, 0, 0, 0};
  EXPECT_TRUE(WithinJointLimits(q));
  q[4] = 81 * kDeg;
  EXPECT_FALSE(WithinJointLimits(q));
  q[4] = 0;
  q[2] = 0.25;
  EXPECT_FALSE(WithinJointLimits(q));
}

TEST(Kinematics, RollPitchYawOfToolDown) {
  const Eigen::Vector3d rpy = RollPitchYaw(ToolDownPose(Eigen::Vector3d::Zero(), kPi).linear());
  EXPECT_NEAR(rpy.x(), kPi, 1e-9);
  EXPECT_NEAR(rpy.y(), 0.0, 1e-9);
  EXPECT_NEAR(rpy.z(), kPi, 1e-9);
  const Eigen::Vector3d rpy2 = RollPitchYaw(ToolDownPose(Eigen::Vector3d::Zero(), 0.5).linear());
  EXPECT_NEAR(rpy2.z(), 0.5, 1e-9);
  EXPECT_NEAR(WrapTwoPi(-0.5), 2 * kPi - 0.5, 1e-12);
}

}  // namespace
}  // namespace needlerl::sim
