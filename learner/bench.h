// `needlerl bench learner`: TD3 updates per second of the exact update a training run does
// (Trainer::TrainUpdates: HER sampling, then Td3::Update, timed by the trainer's own counters
// behind perf/updates_per_s) on the fast preset's NeedleReach trainer (3 × 256, twin critics)
// with a fast prior's preload (10,000 random steps) in its buffer, at batch 256 and 2048, on 1
// and 2 threads, in both precisions; next to the machine's yardstick, measured in the same run:
// OpenBLAS's float32 GEMM of 256 × 256 × 256 on one thread at the fastest of the cores this CPU
// runs (each is timed; where Debian's OpenBLAS, or an OPENBLAS_CORETYPE, takes a lesser one the
// yardstick is still the machine's), and our own kernels' 256³ in each precision (with native
// bf16, its peak). Then "loop": a short training run (4,000 steps after that preload, episodes
// collected between updates) whose own counters give the figure its perf/updates_per_s would
// report, as a ratio to the matching case timed just before and after it. One JSON object:
//   {"threads", "isa", "kernels", "blas", "gemm_gflops", "gemm_core", "blas_cores_gflops",
//    "own_gemm_gflops": {"fp32", "bf16"}, "default_precision",
//    "cases": [{"precision", "batch", "threads", "updates_per_s", "sample_us", "gflops",
//               "gemm_fraction", "gflop_per_update"}],
//    "loop": {"precision", "batch", "threads", "updates", "updates_per_s", "sample_us",
//             "bench_updates_per_s", "bench_ratio"}}
#ifndef NEEDLERL_LEARNER_BENCH_H_
#define NEEDLERL_LEARNER_BENCH_H_

#include <cstdint>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

namespace needlerl::learner {

class Trainer;

// What one timing of a trainer's updates measured, from its PerfCounters.
struct UpdateTiming {
  int64_t updates = 0;
  double busy_s = 0;    // sampling + updating
  double sample_s = 0;  // sampling alone
  double updates_per_s() const { return busy_s > 0 ? updates / busy_s : 0; }
};

// Runs trainer.TrainUpdates in chunks until at least min_seconds of update time have passed
// (at least one chunk), after a short warm-up; the trainer's buffer must hold episodes.
UpdateTiming TimeUpdates(Trainer& trainer, double min_seconds);

// The job spec of the benchmark's training run ("loop"): the fast preset's prior, 4,000 steps of
// training after its preload, evaluated only at the end.
nlohmann::json BenchLoopSpec();

// The job spec of the benchmark's trainer (fast preset, NeedleReach) at this batch and precision.
nlohmann::json BenchTrainerSpec(int batch, const std::string& precision);

// Runs the benchmark and writes its JSON object to `out`; returns a process exit code (1 when a
// case could not run; its error is in the output).
int RunBench(std::ostream& out);

}  // namespace needlerl::learner

#endif  // NEEDLERL_LEARNER_BENCH_H_
