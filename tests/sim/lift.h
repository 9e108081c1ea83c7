// The sim tests' lift criterion, the learner's (learner/stage2.h kLiftM), which sim cannot include.
#ifndef NEEDLERL_TESTS_SIM_LIFT_H_
#define NEEDLERL_TESTS_SIM_LIFT_H_

namespace needlerl::sim {

// The needle point rose this far above its rest height at some step: the needle is lifted.
inline constexpr double kLiftM = 0.010;

}  // namespace needlerl::sim

#endif  // NEEDLERL_TESTS_SIM_LIFT_H_
