// `needlerl bench learner`: TD3 updates/s for 3x256 networks at batch 256 and 2048, one thread,
// with achieved GFLOP/s next to a plain Eigen GEMM of the same shapes, as one JSON object.
#ifndef NEEDLERL_LEARNER_BENCH_H_
#define NEEDLERL_LEARNER_BENCH_H_

#include <ostream>

namespace needlerl::learner {

// Runs the benchmark and writes its JSON object to `out`; returns a process exit code.
int RunBench(std::ostream& out);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_BENCH_H_
