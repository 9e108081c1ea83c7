#include "learner/bench.h"

#include <chrono>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "learner/config.h"
#include "learner/job.h"
#include "learner/kernels.h"
#include "learner/rng.h"
#include "learner/trainer.h"
#include "learner/version.h"

namespace needlerl::learner {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kCaseSeconds = 2.0;
constexpr double kGemmSeconds = 1.0;
// Random steps in the benchmark trainers' buffers: the fast preset prior's preload.
const int64_t kPreloadSteps = Config{}.preload_steps;

// GFLOP/s of C = A · B at 256 × 256 × 256 on one thread, through `product`.
template <typename F>
double GemmGflops(F&& product) {
  constexpr int kN = 256;
  Rng rng(2);
  std::vector<float> a(kN * kN), b(kN * kN), c(kN * kN);
  for (float& v : a) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : b) v = static_cast<float>(rng.Uniform(-1, 1));
  product(a.data(), b.data(), c.data());  // warm-up
  int64_t done = 0;
  const auto start = Clock::now();
  double elapsed = 0;
  while (elapsed < kGemmSeconds) {
    for (int i = 0; i < 16; ++i) product(a.data(), b.data(), c.data());
    done += 16;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  }
  return done * kernels::GemmFlops(kN, kN, kN) / elapsed / 1e9;
}

// A trainer made from `request` and run (on one thread) to its end, then set to `threads`.
Result<std::unique_ptr<Trainer>> RunTrainer(const nlohmann::json& request, int threads) {
  const Result<nlohmann::json> spec = NormalizeSpec(request);
  if (!spec.ok()) return spec.status();
  Result<std::unique_ptr<Trainer>> made = MakeTrainer(*spec);
  if (!made.ok()) return made.status();
  std::unique_ptr<Trainer> trainer = std::move(made).value();
  trainer->SetThreads(1);
  trainer->Run({});
  trainer->SetThreads(threads);
  return trainer;
}

nlohmann::json BenchCase(int batch, int threads, const std::string& precision, double gemm) {
  Result<std::unique_ptr<Trainer>> made = RunTrainer(BenchTrainerSpec(batch, precision), threads);
  if (!made.ok()) return {{"error", made.status().ToString()}};
  Trainer& trainer = **made;
  const UpdateTiming t = TimeUpdates(trainer, kCaseSeconds);
  const double flop = trainer.agent().FlopsPerUpdate(batch);
  const double gflops = t.updates_per_s() * flop / 1e9;
  return {{"precision", precision},
          {"batch", batch},
          {"threads", threads},
          {"updates_per_s", t.updates_per_s()},
          {"sample_us", 1e6 * t.sample_s / t.updates},
          {"gflops", gflops},
          {"gemm_fraction", gflops / gemm},
          {"gflop_per_update", flop / 1e9},
          {"updates_timed", t.updates}};
}

// A short fast-preset training run at the default batch and precision on one thread: its own
// counters over its updates (the figure perf/updates_per_s reports), beside the benchmark case
// of the same network, batch and precision timed just before and just after it.
nlohmann::json LoopCase(double gemm) {
  const Config defaults;
  const int batch = static_cast<int>(defaults.batch_size);
  const std::string precision =
      kernels::PrecisionName(*kernels::ParsePrecision(defaults.precision));
  const nlohmann::json before = BenchCase(batch, 1, precision, gemm);
  Result<std::unique_ptr<Trainer>> made = RunTrainer(BenchLoopSpec(), 1);
  if (!made.ok()) return {{"error", made.status().ToString()}};
  const PerfCounters& p = (*made)->perf();
  const nlohmann::json after = BenchCase(batch, 1, precision, gemm);
  if (before.contains("error")) return before;
  if (after.contains("error")) return after;
  const double busy_s = p.sample_s + p.update_s;
  const double loop = busy_s > 0 ? p.updates / busy_s : 0;
  const double bench =
      0.5 * (before["updates_per_s"].get<double>() + after["updates_per_s"].get<double>());
  return {{"precision", precision},
          {"batch", batch},
          {"threads", 1},
          {"updates", p.updates},
          {"updates_per_s", loop},
          {"sample_us", p.updates > 0 ? 1e6 * p.sample_s / p.updates : 0},
          {"bench_updates_per_s", bench},
          {"bench_ratio", bench > 0 ? loop / bench : 0}};
}

}  // namespace

nlohmann::json BenchLoopSpec() {
  // No evaluation or checkpoint inside the timed part: one validation and one test episode at
  // the end, outside the update counters either way.
  return {{"stage", "prior"},
          {"preset", "fast"},
          {"seed", 1},
          {"config",
           {{"total_steps", kPreloadSteps + 4000},
            {"preload_steps", kPreloadSteps},
            {"eval_every", 1000000},
            {"checkpoint_every", 1000000},
            {"eval_episodes", 1},
            {"val_episodes", 1}}}};
}

nlohmann::json BenchTrainerSpec(int batch, const std::string& precision) {
  return {{"stage", "prior"},
          {"preset", "fast"},
          {"seed", 1},
          {"config",
           {{"batch_size", batch},
            {"precision", precision},
            {"total_steps", kPreloadSteps},
            {"preload_steps", kPreloadSteps},
            {"eval_episodes", 1},
            {"val_episodes", 1}}}};
}

UpdateTiming TimeUpdates(Trainer& trainer, double min_seconds) {
  // The updates' losses do not matter here (a diverging one takes as long): only their time.
  static_cast<void>(trainer.TrainUpdates(4));  // warm-up: sizes every buffer
  const PerfCounters before = trainer.perf();
  UpdateTiming t;
  do {
    static_cast<void>(trainer.TrainUpdates(8));
    const PerfCounters& now = trainer.perf();
    t.updates = now.updates - before.updates;
    t.sample_s = now.sample_s - before.sample_s;
    t.busy_s = t.sample_s + now.update_s - before.update_s;
  } while (t.busy_s < min_seconds);
  return t;
}

namespace {

// The yardstick: OpenBLAS's sgemm of 256³ on one thread at each core this CPU runs, the fastest
// of them named; the BLAS is left at the core it had.
nlohmann::json BlasYardstick() {
  const auto sgemm = [](const float* a, const float* b, float* c) {
    kernels::BlasSgemm(256, 256, 256, a, b, c);
  };
  const std::string kept = kernels::BlasCore();
  nlohmann::json cores = nlohmann::json::object();
  std::string best = kept;
  double best_gflops = GemmGflops(sgemm);
  cores[kept] = best_gflops;
  for (const std::string& core : kernels::BlasCores()) {
    if (core == kept || !kernels::UseBlasCore(core)) continue;
    const double gflops = GemmGflops(sgemm);
    cores[core] = gflops;
    if (gflops > best_gflops) {
      best = core;
      best_gflops = gflops;
    }
  }
  kernels::UseBlasCore(kept);
  return {{"gemm_gflops", best_gflops}, {"gemm_core", best}, {"blas_cores_gflops", cores}};
}

// Our own product of 256³ on one thread in `precision`, on this path.
double OwnGemmGflops(kernels::Precision precision) {
  return GemmGflops([precision](const float* a, const float* b, float* c) {
    kernels::Gemm(precision, kernels::Op::kN, kernels::Op::kN, 256, 256, 256, a, 256, b, 256, c,
                  256);
  });
}

}  // namespace

int RunBench(std::ostream& out) {
  const nlohmann::json yardstick = BlasYardstick();
  const double gemm = yardstick["gemm_gflops"];
  const std::string native = kernels::PrecisionName(kernels::NativePrecision());
  nlohmann::json result = {
      {"threads", {1, 2}},
      {"isa", kernels::Isa()},
      {"kernels", kernels::IsaReport()},
      {"compiler_isa", VectorIsa()},
      {"build", std::string("-march=") + NEEDLERL_MARCH +
                    (std::string_view(NEEDLERL_MARCH) == "native"
                         ? ""
                         : ", AVX-512 and AMX kernels dispatched at run time")},
      {"blas", kernels::BlasName()},
      {"gemm_gflops", gemm},
      {"gemm_core", yardstick["gemm_core"]},
      {"blas_cores_gflops", yardstick["blas_cores_gflops"]},
      {"gemm",
       "OpenBLAS sgemm 256 x 256 x 256, one thread, at the fastest of its cores this CPU runs"},
      {"own_gemm_gflops",
       {{"fp32", OwnGemmGflops(kernels::Precision::kFp32)},
        {"bf16", OwnGemmGflops(kernels::Precision::kBf16)}}},
      {"default_precision", native},
      {"networks", "fast preset: actor and twin critics, 3 x 256 ReLU, NeedleReach shapes"},
      {"flops_counted", "matrix products only (forward, dW, dX)"},
      {"cases", nlohmann::json::array()}};
  for (const char* precision : {"bf16", "fp32"}) {
    for (int batch : {256, 2048}) {
      for (int threads : {1, 2}) {
        result["cases"].push_back(BenchCase(batch, threads, precision, gemm));
      }
    }
  }
  result["loop"] = LoopCase(gemm);
  out << result.dump(2) << "\n";
  for (const auto& c : result["cases"]) {
    if (c.contains("error")) return 1;
  }
  return result["loop"].contains("error") ? 1 : 0;
}

}  // namespace needlerl::learner
