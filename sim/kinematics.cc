#include "sim/kinematics.h"

#include <cmath>

namespace needlerl::sim {
namespace {

// One row of the modified DH table: alpha_{i-1}, a_{i-1}, d offset, theta offset, prismatic.
struct DhRow {
  double alpha;
  double a;
  double d;
  double theta;
  bool prismatic;
};

constexpr std::array<DhRow, 6> kDh = {{
    {kPi / 2, 0.0, 0.0, kPi / 2, false},
    {-kPi / 2, 0.0, 0.0, -kPi / 2, false},
    {kPi / 2, 0.0, -0.4318, 0.0, true},
    {0.0, 0.0, 0.4162, 0.0, false},
    {-kPi / 2, 0.0, 0.0, -kPi / 2, false},
    {-kPi / 2, kWristLink, 0.0, -kPi / 2, false},
}};

// Craig's link transform: RotX(alpha) TransX(a) RotZ(theta) TransZ(d).
Eigen::Isometry3d LinkTransform(const DhRow& row, double q) {
  const double theta = row.prismatic ? row.theta : row.theta + q;
  const double d = row.prismatic ? row.d + q : row.d;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(row.alpha, Eigen::Vector3d::UnitX()));
  t.translate(Eigen::Vector3d(row.a, 0.0, 0.0));
  t.rotate(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()));
  t.translate(Eigen::Vector3d(0.0, 0.0, d));
  return t;
}

// The tip in frame 6: x_tip = -z6, y_tip = -x6, z_tip = y6, 0.0102 m along y6.
Eigen::Isometry3d ToolOffset() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d r;
  r << 0, -1, 0,  //
      0, 0, 1,    //
      -1, 0, 0;
  t.linear() = r;
  t.translation() = Eigen::Vector3d(0.0, kToolTipOffset, 0.0);
  return t;
}

Eigen::Isometry3d MakeBase() {
  // Shaft at q1 = q2 = 0 is -z of the base; aim it at the centre of the tip workspace.
  const Eigen::Vector3d centre(0.0, 0.0, 0.0305);
  const Eigen::Vector3d aim = (centre - RcmPosition()).normalized();
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.linear() =
      Eigen::Quaterniond::FromTwoVectors(-Eigen::Vector3d::UnitZ(), aim).toRotationMatrix();
  base.translation() = RcmPosition();
  return base;
}

// Frames 0..3 rotation for q1, q2 (q3 does not rotate).
Eigen::Matrix3d ShaftRotation(double q1, double q2) {
  Eigen::Isometry3d t =
      LinkTransform(kDh[0], q1) * LinkTransform(kDh[1], q2) * LinkTransform(kDh[2], 0.0);
  return t.linear();
}

// The angle nearest to `hint` among angle + 2 pi k.
double NearestBranch(double angle, double hint) {
  return angle + 2.0 * kPi * std::round((hint - angle) / (2.0 * kPi));
}

}  // namespace

Eigen::Vector3d RcmPosition() { return Eigen::Vector3d(-0.043, 0.074, 0.171); }

const Eigen::Isometry3d& PsmBase() {
  static const Eigen::Isometry3d base = MakeBase();
  return base;
}

Eigen::Isometry3d PsmHinge(const Joints& q) {
  Eigen::Isometry3d t = PsmBase();
  for (int i = 0; i < 6; ++i) t = t * LinkTransform(kDh[i], q[i]);
  return t;
}

Eigen::Isometry3d PsmForward(const Joints& q) {
  static const Eigen::Isometry3d tool = ToolOffset();
  return PsmHinge(q) * tool;
}

Eigen::Isometry3d ToolDownPose(const Eigen::Vector3d& tip_m, double yaw_rad) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  t.translation() = tip_m;
  return t;
}

bool WithinJointLimits(const Joints& q) {
  for (int i = 0; i < 6; ++i) {
    if (!(q[i] >= kJointLower[i] - 1e-9 && q[i] <= kJointUpper[i] + 1e-9)) return false;
  }
  return true;
}

std::optional<Joints> PsmInverse(const Eigen::Isometry3d& tip, double q4_hint) {
  // Work in the base frame.
  const Eigen::Isometry3d local = PsmBase().inverse() * tip;
  const Eigen::Matrix3d r = local.linear();
  const Eigen::Vector3d x_tip = r.col(0), y_tip = r.col(1), z_tip = r.col(2);
  // Joint 6 origin and axes: z6 = -x_tip, x6 = -y_tip.
  const Eigen::Vector3d o6 = local.translation() - kToolTipOffset * z_tip;
  const Eigen::Vector3d z6 = -x_tip, x6 = -y_tip;
  // The wrist link x5 is perpendicular to z6 and lies in the plane of z6 and the RCM.
  const Eigen::Vector3d o6_perp = o6 - o6.dot(z6) * z6;
  if (o6_perp.norm() < 1e-9) return std::nullopt;
  const Eigen::Vector3d x5 = o6_perp.normalized();
  const Eigen::Vector3d o5 = o6 - kWristLink * x5;
  if (o5.norm() < 1e-6) return std::nullopt;
  // Shaft direction z3 = (sin q1 cos q2, -sin q2, -cos q1 cos q2).
  const Eigen::Vector3d z3 = o5.normalized();
  Joints q{};
  q[1] = -std::asin(std::clamp(z3.y(), -1.0, 1.0));
  q[0] = std::atan2(z3.x(), -z3.z());
  q[2] = o5.norm() - kDh[2].d - kDh[3].d;
  // Roll q4: y4 = z5 = x5 x z6, and y4 = R3 (-sin q4, cos q4, 0).
  const Eigen::Matrix3d r3 = ShaftRotation(q[0], q[1]);
  const Eigen::Vector3d z5 = x5.cross(z6).normalized();
  const Eigen::Vector3d v = r3.transpose() * z5;
  q[3] = NearestBranch(std::atan2(-v.x(), v.y()), q4_hint);
  // Pitch q5: x5 in frame 4 is (cos t5, 0, -sin t5), t5 = q5 - pi/2.
  const Eigen::Matrix3d r4 = r3 * Eigen::AngleAxisd(q[3], Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d u = r4.transpose() * x5;
  q[4] = std::atan2(-u.z(), u.x()) + kPi / 2;
  // Yaw q6: x6 in frame 5 is (cos t6, 0, -sin t6), t6 = q6 - pi/2.
  const Eigen::Matrix3d r5 = r4 * LinkTransform(kDh[4], q[4]).linear();
  const Eigen::Vector3d w = r5.transpose() * x6;
  q[5] = std::atan2(-w.z(), w.x()) + kPi / 2;
  for (int i : {4, 5}) {
    if (q[i] > kPi) q[i] -= 2 * kPi;
  }
  if (!WithinJointLimits(q)) return std::nullopt;
  return q;
}

double WrapTwoPi(double angle_rad) {
  double a = std::fmod(angle_rad, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  if (a >= 2.0 * kPi) a = 0.0;
  return a;
}

Eigen::Vector3d RollPitchYaw(const Eigen::Matrix3d& r) {
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return Eigen::Vector3d(WrapTwoPi(roll), pitch, WrapTwoPi(yaw));
}

}  // namespace needlerl::sim
