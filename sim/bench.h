// `needlerl bench sim`: env steps/s for random actions and for the planner on
// NeedlePickAndPlace, one core, printed as one JSON object.
#ifndef NEEDLERL_SIM_BENCH_H_
#define NEEDLERL_SIM_BENCH_H_

#include <ostream>

namespace needlerl::sim {

// Runs the benchmark and writes its JSON object to `out`; returns a process exit code.
int RunBench(std::ostream& out);

}  // namespace needlerl::sim

#endif  // NEEDLERL_SIM_BENCH_H_
