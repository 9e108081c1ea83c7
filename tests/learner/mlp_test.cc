#include "learner/mlp.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace needlerl::learner {
namespace {

using MatrixD = MatrixT<double>;

// L(net) = Σ C ⊙ net(x), so dL/d(output) = C.
double Loss(Mlp<double>& net, const MatrixD& x, const MatrixD& c) {
  MlpCache<double> cache;
  return net.Forward(x, cache).cwiseProduct(c).sum();
}

// Checks Backward's parameter and input gradients against central finite differences.
void CheckGradients(const MlpShape& shape, uint64_t seed) {
  Rng rng(seed);
  Mlp<double> net(shape);
  net.Init(rng);
  const int batch = 5;
  MatrixD x(shape.input_dim, batch), c(shape.output_dim, batch);
  for (double& v : x.reshaped()) v = rng.Uniform(-2, 2);
  for (double& v : c.reshaped()) v = rng.Uniform(-1, 1);

  MlpCache<double> cache;
  net.Forward(x, cache);
  net.Backward(c, cache, /*want_input_grad=*/true);
  const VectorT<double> analytic = net.grads();
  const MatrixD analytic_input = cache.grad[0];

  const double h = 1e-6;
  for (Eigen::Index i = 0; i < net.params().size(); ++i) {
    const double saved = net.params()[i];
    net.params()[i] = saved + h;
    const double up = Loss(net, x, c);
    net.params()[i] = saved - h;
    const double down = Loss(net, x, c);
    net.params()[i] = saved;
    const double numeric = (up - down) / (2 * h);
    ASSERT_NEAR(analytic[i], numeric, 1e-6 * (1 + std::abs(numeric))) << "parameter " << i;
  }
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    MatrixD xp = x, xm = x;
    xp.reshaped()[i] += h;
    xm.reshaped()[i] -= h;
    const double numeric = (Loss(net, xp, c) - Loss(net, xm, c)) / (2 * h);
    ASSERT_NEAR(analytic_input.reshaped()[i], numeric, 1e-6 * (1 + std::abs(numeric)))
        << "input " << i;
  }
}

TEST(MlpGradient, LinearLayer) {
  CheckGradients({.input_dim = 4, .hidden = {}, .output_dim = 3}, 1);
}

TEST(MlpGradient, TanhScaledLayer) {
  CheckGradients({.input_dim = 4,
                  .hidden = {},
                  .output_dim = 3,
                  .output = OutputKind::kTanh,
                  .output_scale = 0.5},
                 2);
}

TEST(MlpGradient, ReluHiddenLayer) {
  CheckGradients({.input_dim = 3, .hidden = {6}, .output_dim = 2}, 3);
}

TEST(MlpGradient, DeepActorAndCritic) {
  CheckGradients({.input_dim = 7,
                  .hidden = {16, 16, 16},
                  .output_dim = 5,
                  .output = OutputKind::kTanh,
                  .output_scale = 0.5},
                 4);
  CheckGradients({.input_dim = 9, .hidden = {16, 16, 16}, .output_dim = 1}, 5);
}

TEST(MlpForward, MatchesHandComputation) {
  Mlp<double> net({.input_dim = 2,
                   .hidden = {2},
                   .output_dim = 1,
                   .output = OutputKind::kTanh,
                   .output_scale = 2.0});
  net.W(0) << 1, -1, 0.5, 2;
  net.B(0) << 0, -10;
  net.W(1) << 3, 4;
  net.B(1) << 0.1;
  MatrixD x(2, 1);
  x << 1, 2;
  MlpCache<double> cache;
  // Hidden: relu(1 - 2) = 0, relu(0.5 + 4 - 10) = 0; output 2 tanh(0.1).
  EXPECT_DOUBLE_EQ(net.Forward(x, cache)(0, 0), 2 * std::tanh(0.1));
  x << 3, 1;  // hidden relu(2) = 2, relu(1.5 + 2 - 10) = 0 -> 2 tanh(6.1)
  EXPECT_DOUBLE_EQ(net.Forward(x, cache)(0, 0), 2 * std::tanh(6.1));
}

TEST(Adam, MatchesHandComputedSteps) {
  Adam<double> adam(2, {.lr = 0.1, .beta1 = 0.9, .beta2 = 0.999, .eps = 1e-8});
  VectorT<double> p(2), g(2);
  p << 1.0, -2.0;
  g << 0.5, -4.0;
  adam.Step(p, g);
  // t = 1: m̂ = g, v̂ = g², step = lr · g / (|g| + eps) ≈ lr · sign(g).
  EXPECT_NEAR(p[0], 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-12);
  EXPECT_NEAR(p[1], -2.0 + 0.1 * 4.0 / (4.0 + 1e-8), 1e-12);
  g << 1.0, 0.0;
  adam.Step(p, g);
  // t = 2 for parameter 0: m = 0.9·0.05 + 0.1·1 = 0.145, v = 0.999·0.00025 + 0.001·1.
  const double m = 0.9 * 0.05 + 0.1 * 1.0, v = 0.999 * 0.00025 + 0.001 * 1.0;
  const double m_hat = m / (1 - 0.81), v_hat = v / (1 - 0.999 * 0.999);
  EXPECT_NEAR(p[0], 1.0 - 0.1 * 0.5 / (0.5 + 1e-8) - 0.1 * m_hat / (std::sqrt(v_hat) + 1e-8),
              1e-12);
  EXPECT_EQ(adam.step(), 2);
}

TEST(Normalizer, MatchesTwoPassStatistics) {
  Rng rng(7);
  const int dim = 3, n = 1000;
  MatrixT<float> x(dim, n);
  for (int j = 0; j < n; ++j) {
    x(0, j) = static_cast<float>(rng.Uniform(5, 7));
    x(1, j) = 0.001f * static_cast<float>(rng.Normal());     // tiny spread: std floors at eps
    x(2, j) = static_cast<float>(rng.Uniform(-1000, 1000));  // clipped to ±200 first
  }
  Normalizer<float> norm(dim);
  norm.Update(x.leftCols(400));
  norm.Update(x.rightCols(600));
  norm.RecomputeStats();
  for (int d = 0; d < dim; ++d) {
    double mean = 0, var = 0;
    for (int j = 0; j < n; ++j) mean += std::clamp<double>(x(d, j), -200, 200);
    mean /= n;
    for (int j = 0; j < n; ++j) var += std::pow(std::clamp<double>(x(d, j), -200, 200) - mean, 2);
    const double std = std::sqrt(std::max(var / n, 1e-4));
    EXPECT_NEAR(norm.mean()[d], mean, 1e-4 * (1 + std::abs(mean))) << "dim " << d;
    EXPECT_NEAR(norm.std()[d], std, 1e-3 * std) << "dim " << d;
  }
  EXPECT_NEAR(norm.std()[1], 0.01, 1e-6);
  MatrixT<float> out(dim, n);
  norm.Normalize(x, out);
  EXPECT_LE(out.maxCoeff(), 5.0f);
  EXPECT_GE(out.minCoeff(), -5.0f);
  const float expected = (x(0, 0) - norm.mean()[0]) / norm.std()[0];
  EXPECT_FLOAT_EQ(out(0, 0), std::clamp(expected, -5.0f, 5.0f));
}

}  // namespace
}  // namespace needlerl::learner
