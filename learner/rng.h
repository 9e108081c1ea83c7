// The learner draws from the simulator's generator (sim/rng.h): one xoshiro256** for both.
#ifndef NEEDLERL_LEARNER_RNG_H_
#define NEEDLERL_LEARNER_RNG_H_

#include "sim/rng.h"

namespace needlerl::learner {

using sim::Rng;

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_RNG_H_
