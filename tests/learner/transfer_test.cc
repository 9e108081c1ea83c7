// Stage 2's pieces, each on its own: the ε schedule, the composite actor loss, behaviour cloning
// with its Q-filter, the variants as config presets, and the preload sources' episodes.
#include <cmath>

#include <gtest/gtest.h>

#include "learner/config.h"
#include "learner/needle_task.h"
#include "learner/stage2.h"
#include "learner/td3.h"
#include "learner/trainer.h"
#include "learner/variants.h"
#include "tests/learner/batch_fixture.h"

namespace needlerl::learner {
namespace {

using test_support::RandomBatch;
using test_support::Spec;

// An agent whose actor updates on every call, without the action penalty (so that the actor
// gradient is the Q terms' alone).
Td3 Agent(uint64_t seed) {
  return Td3(Spec(), {.hidden = {16, 16}, .policy_delay = 1, .action_l2 = 0.0}, seed);
}

TEST(Epsilon, DecaysLinearlyAfterThePreloadOverTheHorizon) {
  Config c;
  c.total_steps = 11000;
  c.preload_steps = 1000;
  c.epsilon_decay_steps = 0;  // the whole stage: 10000 steps after the preload
  EXPECT_EQ(Trainer::EpsilonAt(c, 0), 1.0);
  EXPECT_EQ(Trainer::EpsilonAt(c, 1000), 1.0);
  EXPECT_DOUBLE_EQ(Trainer::EpsilonAt(c, 3500), 0.75);
  EXPECT_DOUBLE_EQ(Trainer::EpsilonAt(c, 6000), 0.5);
  EXPECT_EQ(Trainer::EpsilonAt(c, 11000), 0.0);
  c.epsilon_decay_steps = 2000;
  EXPECT_DOUBLE_EQ(Trainer::EpsilonAt(c, 1500), 0.75);
  EXPECT_EQ(Trainer::EpsilonAt(c, 3000), 0.0);
  EXPECT_EQ(Trainer::EpsilonAt(c, 9000), 0.0);  // stays at 0
}

TEST(LiftOutcome, LiftHoldAndSlipFromTheNeedlePointsRise) {
  const auto outcome = [](std::initializer_list<double> rises_cm) {
    LiftOutcome o;
    for (double cm : rises_cm) o.Observe(cm / 100);
    return o;
  };
  const auto is = [](const LiftOutcome& o, bool lifted, bool held, bool slipped) {
    return o.lifted == lifted && o.held == held && o.slipped == slipped;
  };
  EXPECT_TRUE(is(outcome({0, 0.5, 0.99}), false, false, false));        // never 1 cm up
  EXPECT_TRUE(is(outcome({0, 1.0, 3.4}), true, true, false));           // carried to the end
  EXPECT_TRUE(is(outcome({0, 2.0, 0.2, 0.0}), true, false, true));      // dropped
  EXPECT_TRUE(is(outcome({0, 2.0, 0.5, 1.5, 3.0}), true, true, true));  // dropped, lifted again
  EXPECT_TRUE(is(outcome({}), false, false, false));
}

TEST(CompositeActorLoss, EpsilonZeroIsPlainTd3) {
  Td3 prior = Agent(9);
  Td3 guided = Agent(1), plain = Agent(1);
  Rng rng(2);
  const Batch batch = RandomBatch(32, rng);
  PriorCriticGuidance guidance(prior);
  guidance.set_epsilon(0.0);
  Rng noise_a(3), noise_b(3);
  const UpdateStats a = guided.Update(batch, noise_a, &guidance);
  const UpdateStats b = plain.Update(batch, noise_b);
  ASSERT_TRUE(a.actor_updated && b.actor_updated);
  EXPECT_EQ(guided.actor().grads(), plain.actor().grads());
  EXPECT_EQ(guided.actor().params(), plain.actor().params());
  EXPECT_EQ(a.actor_loss, b.actor_loss);
  EXPECT_NE(guidance.last_mean_q(), 0.0);  // the prior critic was still evaluated
}

TEST(CompositeActorLoss, EpsilonOneFollowsThePriorCriticOnly) {
  Td3 prior = Agent(9);
  Td3 a = Agent(1);
  Td3 b = a;
  // A different new critic must not change the actor's gradient when ε = 1.
  b.critic(0).params() *= -1.5f;
  Rng rng(2);
  const Batch batch = RandomBatch(32, rng);
  PriorCriticGuidance guidance(prior);
  guidance.set_epsilon(1.0);
  const Td3 before = a;
  Rng noise_a(3), noise_b(3);
  a.Update(batch, noise_a, &guidance);
  b.Update(batch, noise_b, &guidance);
  EXPECT_EQ(a.actor().grads(), b.actor().grads());
  EXPECT_NE(a.critic(0).params(), b.critic(0).params());

  // And it is dL/dθ of L = −mean Qⁿ(s¹, A_θ(s²)), checked by central differences.
  const auto loss = [&](Td3 agent) {
    MatrixT<float> s2, s1, sa;
    agent.NormalizeInputs(batch.obs, batch.goal, s2);
    prior.NormalizeInputs(batch.obs, batch.other_goal, s1);
    MlpCache<float> cache, qcache;
    const MatrixT<float> act = agent.actor().Forward(s2, cache);
    sa.resize(s1.rows() + 2, s1.cols());
    sa.topRows(s1.rows()) = s1;
    sa.bottomRows(2) = act / 0.5f;
    return -static_cast<double>(prior.critic(0).Forward(sa, qcache).mean());
  };
  const VectorT<float>& grads = a.actor().grads();
  EXPECT_GT(grads.cwiseAbs().maxCoeff(), 1e-2);  // not trivially zero
  int checked = 0;
  for (int i = 0; i < grads.size(); i += 37) {
    Td3 up = before, down = before;
    const float h = 1e-2f;
    up.actor().params()[i] += h;
    down.actor().params()[i] -= h;
    const double numeric = (loss(up) - loss(down)) / (2 * h);
    EXPECT_NEAR(grads[i], numeric, 0.03 * std::abs(numeric) + 2e-4) << "parameter " << i;
    ++checked;
  }
  EXPECT_GT(checked, 5);
}

// L_bc = λ/B Σ m_j ‖A(s*_j) − a*_j‖ with the pre-update actor; m_j from the updated critic.
TEST(BehaviourCloning, LossGradientAndQFilter) {
  Rng rng(5);
  const Batch batch = RandomBatch(16, rng), demo = RandomBatch(24, rng);
  for (bool q_filter : {false, true}) {
    Td3 with_bc = Agent(1);
    Td3 without = with_bc;
    const Td3 before = with_bc;
    const BehaviourCloning bc{.demo = &demo, .lambda = 2.5, .q_filter = q_filter};
    Rng noise_a(3), noise_b(3);
    const UpdateStats s = with_bc.Update(batch, noise_a, nullptr, &bc);
    const UpdateStats p = without.Update(batch, noise_b);
    ASSERT_TRUE(s.actor_updated);

    // The loss and the kept share, from single-sample Act and Q calls.
    Td3 actor = before;
    double sum = 0;
    int kept = 0;
    std::vector<bool> keep(24);
    for (int j = 0; j < 24; ++j) {
      std::array<float, 2> a{};
      const std::span<const float> obs(demo.obs.col(j).data(), 6), goal(demo.goal.col(j).data(), 3);
      const std::span<const float> a_star(demo.action.col(j).data(), 2);
      actor.Act(obs, goal, a);
      keep[j] = !q_filter || with_bc.Q(obs, goal, a_star) > with_bc.Q(obs, goal, a);
      kept += keep[j];
      if (keep[j]) sum += std::hypot(a[0] - a_star[0], a[1] - a_star[1]);
    }
    EXPECT_NEAR(s.bc_loss, 2.5 * sum / 24, 1e-5);
    EXPECT_DOUBLE_EQ(s.q_filter_kept, kept / 24.0);
    EXPECT_NEAR(s.actor_loss, p.actor_loss + s.bc_loss, 1e-5);
    if (q_filter) {
      EXPECT_GT(kept, 0);
      EXPECT_LT(kept, 24);  // the filter does filter on this batch
    }

    // The added gradient is dL_bc/dθ: central differences of the loss above.
    const auto bc_loss = [&](Td3 agent) {
      double total = 0;
      for (int j = 0; j < 24; ++j) {
        if (!keep[j]) continue;
        std::array<float, 2> a{};
        agent.Act(std::span<const float>(demo.obs.col(j).data(), 6),
                  std::span<const float>(demo.goal.col(j).data(), 3), a);
        total += std::hypot(a[0] - demo.action(0, j), a[1] - demo.action(1, j));
      }
      return 2.5 * total / 24;
    };
    const VectorT<float> added = with_bc.actor().grads() - without.actor().grads();
    EXPECT_GT(added.cwiseAbs().maxCoeff(), 1e-2);  // not trivially zero
    for (int i = 0; i < added.size(); i += 41) {
      Td3 up = before, down = before;
      const float h = 1e-2f;
      up.actor().params()[i] += h;
      down.actor().params()[i] -= h;
      const double numeric = (bc_loss(up) - bc_loss(down)) / (2 * h);
      EXPECT_NEAR(added[i], numeric, 0.05 * std::abs(numeric) + 5e-4) << "parameter " << i;
    }
  }
}

TEST(Variants, ArePresetsOverTheSameConfig) {
  Config c = *Preset("smoke", "target");
  EXPECT_EQ(c.success_threshold_m, 0.005);
  const Config base = c;
  ASSERT_TRUE(ApplyVariant("her_demo_bc", c));
  EXPECT_EQ(c.preload_source, "planner");
  EXPECT_TRUE(c.bc);
  EXPECT_FALSE(c.prior_guidance);
  // Every other field is shared.
  Config again = c;
  ASSERT_TRUE(ApplyVariant("ours", again));
  EXPECT_EQ(ConfigToJson(again), ConfigToJson(base));
  EXPECT_FALSE(ApplyVariant("mine", c));
  EXPECT_EQ(Variants().size(), 7u);
}

// learner.md's table of the paper's variants: who preloads, BC, the prior critic's guidance.
TEST(Variants, ThePapersSevenAreLearnerMdsTable) {
  struct Row {
    const char* name;
    PreloadSource preload;
    bool bc, guidance;
  };
  for (const Row& row : {Row{"ours", PreloadSource::kPrior, false, true},
                         Row{"her", PreloadSource::kRandom, false, false},
                         Row{"her_bc", PreloadSource::kRandom, true, false},
                         Row{"her_demo", PreloadSource::kPlanner, false, false},
                         Row{"her_demo_bc", PreloadSource::kPlanner, true, false},
                         Row{"preload_only", PreloadSource::kPrior, false, false},
                         Row{"guidance_only", PreloadSource::kRandom, false, true}}) {
    const Variant* v = FindVariant(row.name);
    ASSERT_NE(v, nullptr) << row.name;
    EXPECT_EQ(v->preload, row.preload) << row.name;
    EXPECT_EQ(v->bc, row.bc) << row.name;
    EXPECT_EQ(v->guidance, row.guidance) << row.name;
    EXPECT_TRUE(v->paper_peak.has_value()) << row.name;
  }
}

// A NeedlePickAndPlace trainer that only preloads (no updates) from `source`.
std::unique_ptr<Trainer> PreloadOnly(const std::string& source, Config c) {
  c.total_steps = c.preload_steps = 120;
  c.max_steps = 30;
  c.preload_source = source;
  c.eval_episodes = 1;
  const auto task = [&] {
    return MakeNeedleTask({.pick_and_place = true, .max_steps = 30}).value();
  };
  auto trainer = std::make_unique<Trainer>(task(), task(), c, 3, /*channel=*/1, source);
  return trainer;
}

TEST(Preload, SourcesFillTheBufferWithBothGoalChannels) {
  Config c = *Preset("smoke", "target");
  c.hidden_units = 16;
  c.random_eps = 0;
  c.exploration_noise = 0;
  c.planner_noise = 0;
  c.bc = true;
  // A (random, untrained) NeedleReach-shaped prior: what matters is who acts.
  auto reach = MakeNeedleTask({}).value();
  auto prior = std::make_unique<Td3>(reach->spec(), Td3Params{.hidden = {16}}, 11);
  Td3& prior_ref = *prior;
  for (const std::string source : {"random", "prior", "planner"}) {
    auto trainer = PreloadOnly(source, c);
    if (source == "prior") trainer->SetPrior(std::move(prior));
    ASSERT_EQ(trainer->Run({}).outcome, TrainOutcome::kFinished);
    const HerBuffer& buffer = trainer->buffer();
    ASSERT_GE(buffer.num_steps(), 120);
    const TaskSpec& spec = reach->spec();
    ASSERT_NE(trainer->demo_buffer(), nullptr);
    EXPECT_EQ(trainer->demo_buffer()->num_episodes(), buffer.num_episodes());
    auto replay = MakeNeedleTask({.pick_and_place = true, .max_steps = 30}).value();
    int matching = 0, steps = 0;
    for (int64_t i = 0; i < buffer.num_episodes(); ++i) {
      const Episode& e = buffer.episode(i);
      // g2 is the episode's place goal; g1 the needle point in each observation.
      const TaskObservation o = replay->Reset(e.seed);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(e.desired[1][k], o.desired[1][k]);
      EXPECT_EQ(HerBuffer::DesiredGoal(spec, e, 0, 0)[0], o.desired[0][0]);
      std::array<float, 5> a{};
      for (int t = 0; t < e.length; ++t) {
        const std::span<const float> obs(e.obs.data() + t * spec.obs_dim, spec.obs_dim);
        if (source != "planner") {
          prior_ref.Act(obs, std::span<const float>(HerBuffer::DesiredGoal(spec, e, 0, t), 3), a);
        } else if (source == "planner") {
          replay->ScriptedAction(a);
        }
        bool same = true;
        for (int k = 0; k < 5; ++k) same &= a[k] == e.actions[t * 5 + k];
        matching += same;
        ++steps;
        if (source == "planner") replay->Step(std::span<const float>(e.actions).subspan(t * 5, 5));
      }
    }
    // The prior's (noise-free) actor and the planner acted every step; random actions are not
    // the prior's.
    if (source == "random") {
      EXPECT_LT(matching, steps / 10) << source;
    } else {
      EXPECT_EQ(matching, steps) << source;
    }
    // A batch reads g2 (relabelled with the needle point) and g1 unrelabelled.
    Batch batch;
    Rng rng(1);
    buffer.Sample(*replay, 1, 64, 0.0, rng, batch);
    for (int j = 0; j < 64; ++j) {
      EXPECT_FLOAT_EQ(batch.other_goal(0, j), batch.obs(spec.desired_offset[0], j));
    }
  }
}

}  // namespace
}  // namespace needlerl::learner
