#include "learner/bench.h"

#include <chrono>
#include <tuple>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "learner/replay.h"
#include "learner/td3.h"
#include "learner/version.h"

namespace needlerl::learner {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kMinSeconds = 3.0;

// NeedleReach's shapes: 17 obs + 3 goal inputs, 5 actions in ±0.5.
TaskSpec NeedleShape() {
  TaskSpec spec;
  spec.obs_dim = 17;
  spec.goal_dim = 3;
  spec.action_dim = 5;
  spec.action_bound = 0.5;
  spec.max_steps = 50;
  return spec;
}

Batch RandomBatch(const TaskSpec& spec, int batch_size, Rng& rng) {
  Batch b;
  b.Resize(spec, batch_size);
  const auto fill = [&](MatrixT<float>& m, double lo, double hi) {
    for (float& v : m.reshaped()) v = static_cast<float>(rng.Uniform(lo, hi));
  };
  fill(b.obs, -1, 1);
  fill(b.obs_next, -1, 1);
  fill(b.goal, -1, 1);
  fill(b.other_goal, -1, 1);
  fill(b.action, -0.5, 0.5);
  for (int j = 0; j < batch_size; ++j) {
    b.terminated(0, j) = rng.Uniform() < 0.1 ? 1.0f : 0.0f;
    b.reward(0, j) = b.terminated(0, j) - 1.0f;
  }
  return b;
}

// Runs `body` (which does `work` units) until kMinSeconds have passed; returns units per second.
template <typename F>
double Rate(F&& body, int work) {
  body();  // warm-up: sizes every buffer
  int64_t done = 0;
  const auto start = Clock::now();
  double elapsed = 0;
  while (elapsed < kMinSeconds) {
    body();
    done += work;
    elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  }
  return static_cast<double>(done) / elapsed;
}

// The (M, K, N) of every matrix product of one policy_delay cycle (2 updates) of TD3 at batch B:
// forward W·X (out, in, B), weight gradient dZ·Xᵀ (out, B, in), input gradient Wᵀ·dZ (in, out, B).
std::vector<std::tuple<int, int, int>> ProductShapes(const std::vector<int>& actor_dims,
                                                     const std::vector<int>& critic_dims, int b) {
  std::vector<std::tuple<int, int, int>> shapes;
  const auto forward = [&](const std::vector<int>& d) {
    for (size_t i = 0; i + 1 < d.size(); ++i) shapes.emplace_back(d[i + 1], d[i], b);
  };
  const auto weight_grads = [&](const std::vector<int>& d) {
    for (size_t i = 0; i + 1 < d.size(); ++i) shapes.emplace_back(d[i + 1], b, d[i]);
  };
  const auto input_grads = [&](const std::vector<int>& d, size_t first) {
    for (size_t i = first; i + 1 < d.size(); ++i) shapes.emplace_back(d[i], d[i + 1], b);
  };
  for (int update = 0; update < 2; ++update) {
    forward(actor_dims);                               // target actor
    for (int c = 0; c < 2; ++c) forward(critic_dims);  // target critics
    for (int c = 0; c < 2; ++c) {
      forward(critic_dims);
      weight_grads(critic_dims);
      input_grads(critic_dims, 1);
    }
  }
  forward(actor_dims);  // the actor step
  forward(critic_dims);
  input_grads(critic_dims, 0);
  weight_grads(actor_dims);
  input_grads(actor_dims, 1);
  return shapes;
}

// GFLOP/s of plain Eigen products C = A·B of the given shapes, run back to back.
double GemmGflops(const std::vector<std::tuple<int, int, int>>& shapes, Rng& rng) {
  std::vector<MatrixT<float>> a, b, c;
  double flops = 0;
  for (const auto& [m, k, n] : shapes) {
    a.push_back(
        MatrixT<float>::NullaryExpr(m, k, [&] { return static_cast<float>(rng.Uniform()); }));
    b.push_back(
        MatrixT<float>::NullaryExpr(k, n, [&] { return static_cast<float>(rng.Uniform()); }));
    c.emplace_back(m, n);
    flops += 2.0 * m * k * n;
  }
  const double cycles_per_s = Rate(
      [&] {
        for (size_t i = 0; i < shapes.size(); ++i) c[i].noalias() = a[i] * b[i];
      },
      1);
  return cycles_per_s * flops / 1e9;
}

nlohmann::json BenchCase(int batch_size) {
  const TaskSpec spec = NeedleShape();
  Td3Params params;  // 3 × 256
  Td3 agent(spec, params, 1);
  Rng rng(2), noise(3);
  const Batch batch = RandomBatch(spec, batch_size, rng);
  const double updates_per_s = Rate(
      [&] {
        agent.Update(batch, noise);
        agent.Update(batch, noise);
      },
      2);
  const double gflops = updates_per_s * agent.FlopsPerUpdate(batch_size) / 1e9;

  std::vector<int> actor_dims{spec.obs_dim + spec.goal_dim}, critic_dims{actor_dims[0] + 5};
  for (int h : params.hidden) {
    actor_dims.push_back(h);
    critic_dims.push_back(h);
  }
  actor_dims.push_back(spec.action_dim);
  critic_dims.push_back(1);
  const double gemm = GemmGflops(ProductShapes(actor_dims, critic_dims, batch_size), rng);
  return {{"batch", batch_size},
          {"updates_per_s", updates_per_s},
          {"gflops", gflops},
          {"gemm_gflops", gemm},
          {"gemm_fraction", gflops / gemm},
          {"gflop_per_update", agent.FlopsPerUpdate(batch_size) / 1e9}};
}

}  // namespace

int RunBench(std::ostream& out) {
  Eigen::setNbThreads(1);
  nlohmann::json result = {
    {"threads", 1},
    {"isa", VectorIsa()},
#if defined(NEEDLERL_MARCH_NATIVE)
    {"build", "-march=native"},
#else
    {"build", "generic (NEEDLERL_NATIVE=OFF)"},
#endif
    {"eigen", EigenVersion()},
    {"networks", "actor and twin critics, 3 x 256 ReLU, float32"},
    {"flops_counted", "matrix products only (forward, dW, dX)"},
    {"cases", nlohmann::json::array()}
  };
  for (int batch : {256, 2048}) result["cases"].push_back(BenchCase(batch));
  out << result.dump(2) << "\n";
  return 0;
}

}  // namespace needlerl::learner
