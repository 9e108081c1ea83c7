#include <string>

#include "sim/env.h"

namespace needlerl::sim {

std::string OdeVersion() { return NEEDLERL_ODE_VERSION; }

}  // namespace needlerl::sim
