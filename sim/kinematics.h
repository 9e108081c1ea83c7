// Kinematics of the dVRK Patient Side Manipulator (PSM): forward kinematics from the modified
// Denavit-Hartenberg table of ../shared/design/sim.md, joint limits, and a closed-form inverse for
// a tool-down tip pose with a yaw.
//
// Frames. The arm's base frame has its origin at the remote centre of motion (RCM), which sits at
// kRcmPosition in the task frame; the base is rotated so that the shaft at q1 = q2 = 0 points from
// the RCM at the centre of the tip workspace. The tip frame follows the dVRK tool-tip convention:
// z along the tool (pointing out of the jaws), x along the jaw hinge axis, y the direction in
// which the two jaws close onto each other. A tool-down pose with yaw psi is
// R = RotZ(psi) * RotX(pi): z = (0, 0, -1), x = (cos psi, sin psi, 0).
//
// All functions are pure and thread-safe.
#ifndef NEEDLERL_SIM_KINEMATICS_H_
#define NEEDLERL_SIM_KINEMATICS_H_

#include <array>
#include <optional>

#include <Eigen/Geometry>

namespace needlerl::sim {

// Joint positions q1..q6: radians, except q3 (the insertion) in metres.
using Joints = std::array<double, 6>;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDeg = kPi / 180.0;

// Joint limits (q1 +-91 deg, q2 +-53 deg, q3 [0, 0.24] m, q4 +-260 deg, q5 +-80 deg, q6 +-80 deg).
inline constexpr Joints kJointLower = {-91 * kDeg,  -53 * kDeg, 0.0,
                                       -260 * kDeg, -80 * kDeg, -80 * kDeg};
inline constexpr Joints kJointUpper = {91 * kDeg,  53 * kDeg, 0.24,
                                       260 * kDeg, 80 * kDeg, 80 * kDeg};
// Jaw opening (total angle between the two jaws) limits, radians.
inline constexpr double kJawLower = -20 * kDeg;
inline constexpr double kJawUpper = 80 * kDeg;

// Distance from the last joint (the jaw hinge) to the jaw tip along the tool axis, metres.
inline constexpr double kToolTipOffset = 0.0102;
// Length of the wrist link between joints 5 and 6 (a5 of the DH table), metres.
inline constexpr double kWristLink = 0.0091;

// The RCM in the task frame, metres.
Eigen::Vector3d RcmPosition();

// The base frame of the arm in the task frame (origin at the RCM).
const Eigen::Isometry3d& PsmBase();

// Tip frame in the task frame for joint positions q (limits are not checked).
Eigen::Isometry3d PsmForward(const Joints& q);

// Hinge frame (the frame of joint 6 carrying the jaws) in the task frame.
Eigen::Isometry3d PsmHinge(const Joints& q);

// The tool-down tip frame at position tip_m with yaw yaw_rad (see the header comment).
Eigen::Isometry3d ToolDownPose(const Eigen::Vector3d& tip_m, double yaw_rad);

// True when every joint lies within its limits (with a tolerance of 1e-9).
bool WithinJointLimits(const Joints& q);

// Closed-form inverse kinematics: joint positions whose tip frame is `tip`, choosing the branch
// with the wrist bent less than 90 degrees and q4 nearest to q4_hint (rad). Returns nullopt when
// the pose is singular or the solution violates a joint limit.
std::optional<Joints> PsmInverse(const Eigen::Isometry3d& tip, double q4_hint);

// Roll, pitch, yaw (Z-Y-X convention, R = RotZ(yaw) RotY(pitch) RotX(roll)) of a rotation.
// Roll and yaw are reported in [0, 2 pi) so that the tool-down start pose (roll pi, yaw pi) is far
// from the wrap-around; pitch is in [-pi/2, pi/2].
Eigen::Vector3d RollPitchYaw(const Eigen::Matrix3d& rotation);

// Wraps an angle into [0, 2 pi).
double WrapTwoPi(double angle_rad);

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_KINEMATICS_H_
