#include "learner/td3.h"

#include <atomic>
#include <cstdlib>

#include <gtest/gtest.h>

#include "tests/learner/batch_fixture.h"

// Counts heap allocations (malloc is what Eigen and operator new both end in) so the test can
// show a training step makes none. Not under AddressSanitizer, which owns malloc itself.
#if defined(__SANITIZE_ADDRESS__)
#define NEEDLERL_COUNT_MALLOC 0
#else
#define NEEDLERL_COUNT_MALLOC 1
namespace {
std::atomic<int64_t> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(size_t size);
void* __libc_calloc(size_t n, size_t size);
void* __libc_realloc(void* p, size_t size);
void* malloc(size_t size) {
  ++g_allocations;
  return __libc_malloc(size);
}
void* calloc(size_t n, size_t size) {
  ++g_allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, size_t size) {
  ++g_allocations;
  return __libc_realloc(p, size);
}
}
#endif

namespace needlerl::learner {
namespace {

using test_support::RandomBatch;
using test_support::Spec;

#if NEEDLERL_COUNT_MALLOC
// Allocations of 12 updates after the first two (the critic-only and the actor step have then
// both run once at this batch size).
int64_t AllocationsOfUpdates(Td3& agent, int batch_size) {
  Rng rng(2), noise(3);
  const Batch batch = RandomBatch(batch_size, rng);
  agent.Update(batch, noise);
  agent.Update(batch, noise);
  const int64_t before = g_allocations.load();
  for (int i = 0; i < 12; ++i) agent.Update(batch, noise);
  return g_allocations.load() - before;
}
#endif

// On every path but the BLAS's every product is ours, so a step allocates nothing at all.
TEST(Td3, TrainingStepAllocatesNothingAfterWarmUp) {
#if !NEEDLERL_COUNT_MALLOC
  GTEST_SKIP() << "malloc is AddressSanitizer's in this build";
#else
  if (kernels::Isa() == "generic") GTEST_SKIP() << "bf16 goes through the BLAS here";
  Td3 agent(Spec(), {.hidden = {32, 32}, .precision = kernels::Precision::kBf16}, 1);
  EXPECT_EQ(AllocationsOfUpdates(agent, 64), 0);
  // The counter does see Eigen's allocations: a new batch size resizes the work buffers.
  Rng rng(2), noise(3);
  const int64_t before = g_allocations.load();
  agent.Update(RandomBatch(65, rng), noise);
  EXPECT_GT(g_allocations.load() - before, 0);
#endif
}

// In fp32 at the presets' sizes (3 × 256) neither our code nor OpenBLAS allocates. (OpenBLAS's
// small-matrix kernels, which it takes for products of under about 64³, malloc a little on
// every call; that is the library's, not ours.)
TEST(Td3, Fp32TrainingStepAtPresetSizeAllocatesNothing) {
#if !NEEDLERL_COUNT_MALLOC
  GTEST_SKIP() << "malloc is AddressSanitizer's in this build";
#else
  Td3 agent(Spec(), {.hidden = {256, 256, 256}}, 1);
  EXPECT_EQ(AllocationsOfUpdates(agent, 256), 0);
#endif
}

// With two threads the twin critics update side by side and the large products split, yet every
// parameter comes out bit for bit as on one thread, in both precisions.
TEST(Td3, TwoThreadsGiveTheBitsOfOne) {
  for (const auto precision : {kernels::Precision::kFp32, kernels::Precision::kBf16}) {
    SCOPED_TRACE(kernels::PrecisionName(precision));
    const Td3Params params{.hidden = {256, 256}, .precision = precision};
    Td3 one(Spec(), params, 1), two(Spec(), params, 1);
    two.SetThreads(2);
    Rng rng(2), noise_one(3), noise_two(3);
    const Batch batch = RandomBatch(1024, rng);  // 256 × 1024 × 256 products: split
    for (int i = 0; i < 4; ++i) {
      const UpdateStats a = one.Update(batch, noise_one), b = two.Update(batch, noise_two);
      EXPECT_EQ(a.critic_loss, b.critic_loss);
      EXPECT_EQ(a.actor_loss, b.actor_loss);
    }
    EXPECT_EQ(one.actor().params(), two.actor().params());
    EXPECT_EQ(one.critic(0).params(), two.critic(0).params());
    EXPECT_EQ(one.critic(1).params(), two.critic(1).params());
    EXPECT_EQ(one.critic_target(1).params(), two.critic_target(1).params());
  }
}

TEST(Td3, DelayedActorAndPolyakTargets) {
  const double tau = 0.05;
  Td3 agent(Spec(), {.hidden = {16}, .tau = tau, .policy_delay = 2}, 1);
  Rng rng(2), noise(3);
  const Batch batch = RandomBatch(32, rng);
  const VectorT<float> actor0 = agent.actor().params();
  const VectorT<float> critic_target0 = agent.critic_target(0).params();
  EXPECT_EQ(agent.critic_target(0).params(), agent.critic(0).params());  // targets start equal

  UpdateStats s1 = agent.Update(batch, noise);
  EXPECT_FALSE(s1.actor_updated);
  EXPECT_EQ(agent.actor().params(), actor0);                   // no actor step yet
  EXPECT_EQ(agent.critic_target(0).params(), critic_target0);  // nor target update
  EXPECT_NE(agent.critic(0).params(), critic_target0);         // but the critic learned

  UpdateStats s2 = agent.Update(batch, noise);
  EXPECT_TRUE(s2.actor_updated);
  EXPECT_NE(agent.actor().params(), actor0);
  // target ← (1 − τ) target + τ online, after the second critic step.
  const VectorT<double> expected =
      (1 - tau) * critic_target0.cast<double>() + tau * agent.critic(0).params().cast<double>();
  EXPECT_LT((agent.critic_target(0).params().cast<double>() - expected).cwiseAbs().maxCoeff(),
            1e-6);
  EXPECT_TRUE(std::isfinite(s2.critic_loss) && std::isfinite(s2.actor_loss));
}

TEST(Td3, ActionsStayWithinTheBound) {
  Td3 agent(Spec(), {.hidden = {16}}, 5);
  agent.actor().params() *= 100.0f;  // saturate the tanh
  std::array<float, 6> obs{1, -1, 2, -2, 3, -3};
  std::array<float, 3> goal{0.5f, 0.5f, 0.5f};
  std::array<float, 2> a{};
  agent.Act(obs, goal, a);
  for (float v : a) {
    EXPECT_LE(std::abs(v), 0.5f);
    EXPECT_GT(std::abs(v), 0.4f);
  }
}

}  // namespace
}  // namespace needlerl::learner
