// NOR's representation (baselines.md 3.2): the horizon distribution, the distance, the
// negative memory and the loss against hand-computed values (both stop-gradients included), and
// that an update makes each inverse-goal prediction pick out its own target (a sign or gradient
// error does not).
#include "lesson/baselines/nor_repr.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <thread>

#include "lesson/baselines/nor.h"
#include "lesson/exp/analysis.h"
#include "lesson/exp/run.h"
#include "lesson/io/archive.h"
#include "error_of.h"
#include "run_util.h"

namespace lesson {
namespace {

using baselines::MetaBatch;
using baselines::NorRepresentation;


TEST(NorRepr, HorizonsWeighGammaToTheKWithTheTailOnTheLast) {
  const auto p = baselines::nor_horizon_probs(10, 0.99);
  ASSERT_EQ(p.size(), 10u);
  // gamma^k for k < c-1 and gamma^(c-1) / (1 - gamma) for the last sum to 1 / (1 - gamma): so
  // P(k) = (1 - gamma) gamma^k and P(c - 1) = gamma^(c - 1), about 91% (baselines.md 3.2).
  for (int k = 0; k < 9; ++k) EXPECT_NEAR(p[k], 0.01 * std::pow(0.99, k), 1e-12) << k;
  EXPECT_NEAR(p[9], std::pow(0.99, 9), 1e-12);
}

TEST(NorRepr, DistanceIsTauTimesTheSummedHuber) {
  // h(0.05) = 0.05^2 / (2 * 0.1) = 0.0125 (inside kappa); h(1) = 1 - 0.05 (outside).
  const auto d = baselines::nor_distance(torch::tensor({0.f, 0.f}), torch::tensor({0.05f, 1.f}), 2.0, 0.1);
  EXPECT_NEAR(d.item<double>(), 2 * (0.0125 + 0.95), 1e-6);
  // Rows against rows broadcast to a [B, M] table.
  const auto t = baselines::nor_distance(torch::zeros({3, 1, 2}), torch::ones({1, 4, 2}), 1.0, 0.1);
  EXPECT_EQ(t.sizes(), (c10::IntArrayRef{3, 4}));
}

TEST(NorRepr, MemoryKeepsTheMostRecentRowsAndStartsAtZero) {
  baselines::NegativeMemory m(3, 1);
  EXPECT_TRUE(m.rows().equal(torch::zeros({3, 1})));
  m.push(test::column({1, 2}));
  EXPECT_TRUE(m.rows().equal(test::column({1, 2, 0})));
  m.push(test::column({3, 4}));  // 1 is the oldest: overwritten
  EXPECT_TRUE(m.rows().equal(test::column({4, 2, 3})));
}

// B = 2, d = 1, tau = 1, kappa = 1 (h(u) = u^2 / 2 inside 1, |u| - 1/2 outside); p = (0, 1),
// targets (0.5, 1), memory (0, 0.5).
TEST(NorRepr, LossAndItsGradientByHand) {
  torch::Tensor p = test::column({0, 1}).requires_grad_(true);
  const auto l = baselines::nor_loss(p, test::column({0.5, 1}), test::column({0, 0.5}), 1.0, 1.0);
  // close: (D(0, 0.5) + D(1, 1)) / 2 = (0.125 + 0) / 2.
  EXPECT_NEAR(l.close.item<double>(), 0.0625, 1e-6);
  // log Z_0 = log((e^0 + e^-0.125) / 2); log Z_1 = log((e^-0.5 + e^-0.125) / 2).
  const double log_z0 = std::log((1 + std::exp(-0.125)) / 2), log_z1 = std::log((std::exp(-0.5) + std::exp(-0.125)) / 2);
  EXPECT_NEAR(l.log_z[0].item<double>(), log_z0, 1e-6);
  EXPECT_NEAR(l.log_z[1].item<double>(), log_z1, 1e-6);
  // far: only b = 1, against the previous sample's target 0.5: exp(-D(1, 0.5) - log Z_1).
  const double far = std::exp(-0.125 - log_z1);
  EXPECT_NEAR(l.far.item<double>(), far, 1e-6);
  EXPECT_NEAR(l.total.item<double>(), 0.0625 + far, 1e-6);
  l.total.backward();
  // dp_0: close only, (p_0 - 0.5) / 2. dp_1: close 0, far * -(p_1 - 0.5); with no gradient
  // through log Z (a gradient there would add far * 0.7037 to it).
  EXPECT_NEAR(p.grad()[0][0].item<double>(), -0.25, 1e-6);
  EXPECT_NEAR(p.grad()[1][0].item<double>(), -0.5 * far, 1e-6);
}

// The loop that computes log Z against the tensor formula it replaced, on both sides of kappa
// (memory rows near and far from the predictions) and with scores far below zero (tau = 50),
// where a logsumexp without its maximum taken out would underflow to -inf.
TEST(NorRepr, LogPartitionMatchesTheTensorFormula) {
  torch::manual_seed(3);
  const auto p = torch::randn({7, 3}), memory = torch::cat({p.narrow(0, 0, 4) + 0.05, torch::randn({46, 3}) * 2});
  for (const double tau : {2.0, 50.0}) {
    const auto scores = -baselines::nor_distance(p.unsqueeze(1), memory.unsqueeze(0), tau, 0.1);
    const auto expected = torch::logsumexp(scores, 1) - std::log(50.0);
    const auto got = baselines::nor_log_partition(p, memory, tau, 0.1);
    ASSERT_TRUE(torch::isfinite(got).all().item<bool>());
    EXPECT_TRUE(torch::allclose(got, expected, 1e-5, 1e-5)) << got << expected;
  }
}

// A toy chain of meta-transitions: 2-D states moved by 0.3 * a each step, c = 4.
MetaBatch walks(int n, int c, Rng& rng, bool short_last = false) {
  MetaBatch b;
  b.n = n;
  for (int i = 0; i < n; ++i) {
    float s[2] = {static_cast<float>(rng.uniform(-2, 2)), static_cast<float>(rng.uniform(-2, 2))};
    b.start.insert(b.start.end(), s, s + 2);
    const int len = short_last && i == n - 1 ? 2 : c;
    for (int t = 0; t < c; ++t) {
      const bool live = t < len;
      b.states.insert(b.states.end(), s, s + 2);
      for (int j = 0; j < 2; ++j) {
        const float a = live ? static_cast<float>(rng.uniform(-1, 1)) : 0.f;
        b.actions.push_back(a);
        s[j] += 0.3f * a;
      }
    }
    b.end.insert(b.end.end(), s, s + 2);
    b.length.push_back(len);
  }
  return b;
}

baselines::NorReprConfig tiny(int c) {
  baselines::NorReprConfig cfg;
  cfg.c = c;
  cfg.f_hidden = {32, 32};
  cfg.psi_hidden = {64, 64};
  cfg.lr = 1e-3;
  cfg.batch = 64;
  cfg.memory = 256;
  return cfg;
}

TEST(NorRepr, TargetsAreTheStateAfterTheHorizonOrTheEndState) {
  Rng rng(1), init(2);
  NorRepresentation r(2, 2, tiny(4), init);
  const MetaBatch b = walks(3, 4, rng, /*short_last=*/true);
  auto f = [&](const float* s) { return r.f(torch::from_blob(const_cast<float*>(s), {1, 2})); };
  const auto z = r.targets(b, {0, 3, 3});
  EXPECT_TRUE(z[0].equal(f(b.states.data() + (0 * 4 + 1) * 2)[0]));  // k = 0: s_t+1
  EXPECT_TRUE(z[1].equal(f(b.end.data() + 1 * 2)[0]));               // k = c - 1: the end state
  EXPECT_TRUE(z[2].equal(f(b.end.data() + 2 * 2)[0]));               // length 2: clipped to the end
}

// The learning check: after 400 updates, each prediction phi(s, A) is nearer its own target than
// another row's in 9 of 10 pairs or more (0.64 before). (The loss itself need not fall: from
// an f near zero, close ~ 0 and far ~ 1, and both grow as z spreads out.)
TEST(NorRepr, LearnsToPredictWhereTheActionsLead) {
  Rng rng(3), init(4);
  NorRepresentation r(2, 2, tiny(4), init);
  const MetaBatch held_out = walks(256, 4, rng);
  auto retrieval = [&] {
    const auto p = r.predict(torch::from_blob(const_cast<float*>(held_out.start.data()), {256, 2}),
                             torch::from_blob(const_cast<float*>(held_out.actions.data()), {256, 8}));
    const auto z = r.targets(held_out, std::vector<int>(256, 3));
    const auto own = baselines::nor_distance(p, z, 2.0, 0.1);
    const auto other = baselines::nor_distance(p, torch::roll(z, {1}, {0}), 2.0, 0.1);
    return (own < other).to(torch::kFloat32).mean().item<double>();
  };
  const double before = retrieval();
  double first = 0, last = 0;
  for (int i = 0; i < 400; ++i) {
    const double l = r.learn(walks(64, 4, rng), rng).loss;
    if (i < 40) first += l / 40;
    if (i >= 360) last += l / 40;
  }
  const double after = retrieval();
  std::printf("retrieval %.2f -> %.2f; loss %.3f -> %.3f\n", before, after, first, last);
  EXPECT_LT(before, 0.8);
  EXPECT_GE(after, 0.9);
}

TEST(NorRepr, StateRoundTripsTheMemory) {
  Rng rng(5), init(6), init2(7);
  NorRepresentation a(2, 2, tiny(4), init), b(2, 2, tiny(4), init2);
  for (int i = 0; i < 3; ++i) a.learn(walks(64, 4, rng), rng);
  io::Archive ar;
  rl::StateIo out = rl::StateIo::saving(ar);
  a.state(out);
  rl::StateIo in = rl::StateIo::loading(ar);
  b.state(in);
  EXPECT_TRUE(a.memory().rows().equal(b.memory().rows()));
  EXPECT_FALSE(a.memory().rows().equal(torch::zeros({256, 2})));
  const MetaBatch probe = walks(8, 4, rng);
  Rng r1(9), r2(9);
  EXPECT_EQ(a.learn(probe, r1).loss, b.learn(probe, r2).loss);
}


// ---- the NOR agent -----------------------------------------------------------------------------

hrl::TrainConfig nor_run(long steps, std::vector<std::string> sets = {}, uint64_t seed = 1,
                        const std::string& preset = "point-maze") {
  sets.insert(sets.begin(), {"phi.method=nor", "nor.batch=16", "nor.initial_episodes=1", "nor.low_hidden=16,16",
                             "nor.high_hidden=16,16", "nor.f_hidden=16", "nor.psi_hidden=16",
                             "nor.repr_memory=64", "env.max_episode_steps=60"});
  return test::small(preset, steps, sets, seed);
}

// NOR's images variant is the env's (its x, y zeroed in f, the learners' inputs and the view).
TEST(Nor, RunsOnAnImagesTask) {
  baselines::Nor agent(nor_run(100000, {}, 1, "ant-maze-img"));
  const hrl::EpisodeStats st = test::expect_runs_on_images(agent, 3, "nor");
  EXPECT_GT(st.get("phi_updates"), 0);
  EXPECT_TRUE(std::isfinite(st.get("phi_loss")));
}

TEST(Nor, CarriedContextKeepsTheAbsoluteTargetAndRewardsUseTheCurrentF) {
  baselines::Nor agent(nor_run(100000));
  agent.train_episode();
  agent.train_episode();
  const hrl::EpisodeStats st = agent.train_episode();  // 18 meta-transitions: the batch's 16 are there
  // The progress row splits the representation's loss into its close and far terms.
  ASSERT_GT(st.get("phi_updates"), 0);
  EXPECT_GT(st.get("phi_slowness"), 0);
  EXPECT_GT(st.get("phi_push"), 0);
  EXPECT_NEAR(st.get("phi_slowness") + st.get("phi_push"), st.get("phi_loss"), 1e-6 * std::max(1.0, st.get("phi_loss")));  // float32 terms
  ASSERT_GT(agent.low_replay().size(), 100);
  // The low level's reward of stored transitions, recomputed with the current f.
  rl::TransitionReplay::Batch all;
  Rng rng(2);
  agent.low_replay().sample(agent.low_replay().size(), rng, all);
  std::vector<float> rewards;
  const int n = agent.low_replay().size();
  agent.low_rewards(all.obs, all.next_obs, n, rewards);
  const int obs_dim = static_cast<int>(agent.train_env().spec().observation.dim()), x = obs_dim + 2;
  for (int i = 0; i < n; i += 37) {
    float z[2], z_next[2];
    agent.representation().encode(all.obs.data() + i * x, 1, z);
    agent.representation().encode(all.next_obs.data() + i * x, 1, z_next);
    const float* g = all.obs.data() + i * x + obs_dim;
    const double d2 = std::pow(z_next[0] - z[0] - g[0], 2) + std::pow(z_next[1] - z[1] - g[1], 2);
    EXPECT_NEAR(rewards[i], -std::sqrt(d2 + 1e-10), 1e-4) << i;
  }
  // Collected with f fixed: every stored step carries its context (f(s') + g' = f(s) + g) but the
  // first (zero context, then the first meta action) and the 5 that end a period of c = 10.
  baselines::Nor fixed(nor_run(100000));
  fixed.train_episode(/*collect_only=*/true);
  ASSERT_EQ(fixed.low_replay().size(), 60);
  fixed.low_replay().sample(60, rng, all);
  int carried = 0;
  for (int i = 0; i < 60; ++i) {
    float z[2], z_next[2];
    fixed.representation().encode(all.obs.data() + i * x, 1, z);
    fixed.representation().encode(all.next_obs.data() + i * x, 1, z_next);
    const float* g = all.obs.data() + i * x + obs_dim;
    const float* g_next = all.next_obs.data() + i * x + obs_dim;
    if (std::abs(z_next[0] + g_next[0] - z[0] - g[0]) < 1e-5 && std::abs(z_next[1] + g_next[1] - z[1] - g[1]) < 1e-5)
      ++carried;
  }
  EXPECT_EQ(carried, 60 - 1 - 5);
  std::vector<float> g{1.f, -2.f};
  const std::vector<float> zs{0.5f, 0.5f}, zn{1.5f, -0.5f};
  baselines::Nor::carry(g, zs, zn);
  EXPECT_EQ(g, (std::vector<float>{0.f, -1.f}));  // f(s') + g' = f(s) + g
}

// With the low actor's own actions under the stored goal, the stored goal scores best (zero
// error) against every other candidate.
TEST(Nor, OffPolicyCorrectionKeepsAGoalThatExplainsTheActions) {
  baselines::Nor agent(nor_run(100000, {"nor.low_noise=0"}));
  agent.train_episode();
  agent.train_episode();  // updates ran: the low actor depends on its context
  const int c = agent.c(), obs_dim = static_cast<int>(agent.train_env().spec().observation.dim());
  MetaBatch b;
  b.n = 2;
  Rng rng(4);
  std::vector<float> goals{3.f, -4.f, -6.f, 2.f};
  for (int i = 0; i < 2; ++i) {
    std::vector<float> s(obs_dim);
    for (float& v : s) v = static_cast<float>(rng.uniform(-1, 1));
    b.start.insert(b.start.end(), s.begin(), s.end());
    float z0[2];
    agent.representation().encode(s.data(), 1, z0);
    for (int t = 0; t < c; ++t) {
      std::vector<float> st(s);
      for (float& v : st) v += 0.05f * t;
      float zt[2];
      agent.representation().encode(st.data(), 1, zt);
      std::vector<float> x(st);
      x.push_back(goals[2 * i] + z0[0] - zt[0]);
      x.push_back(goals[2 * i + 1] + z0[1] - zt[1]);
      std::vector<float> a(2);
      agent.low().act(x, a);
      b.states.insert(b.states.end(), st.begin(), st.end());
      b.actions.insert(b.actions.end(), a.begin(), a.end());
    }
    std::vector<float> end(s);
    for (float& v : end) v += 0.05f * c;
    b.end.insert(b.end.end(), end.begin(), end.end());
    b.length.push_back(c);
  }
  std::vector<float> corrected = goals;
  agent.correct_goals(b, corrected, rng);
  EXPECT_EQ(corrected, goals);
  // A goal that explains nothing is replaced.
  std::vector<float> wrong{-9.f, 9.f, 9.f, -9.f};
  agent.correct_goals(b, wrong, rng);
  EXPECT_NE(wrong, (std::vector<float>{-9.f, 9.f, 9.f, -9.f}));
}

TEST(Nor, BadConfigurationsNameTheirKey) {
  auto e = test::error_of([] { baselines::Nor agent(nor_run(1000, {"nor.low_hidden=16"})); });
  EXPECT_NE(e.find("nor.low_hidden"), std::string::npos) << e;
  e = test::error_of([] { baselines::Nor agent(nor_run(1000, {"nor.c=60"})); });
  EXPECT_NE(e.find("nor.c = 60"), std::string::npos) << e;
}

// Table 1 across methods: `lesson slowness` measures NOR's f like LESSON's phi.
TEST(Nor, SlownessTableMeasuresItsF) {
  baselines::Nor agent(nor_run(100000));
  agent.train_episode();
  const auto rows = exp::slowness_table(agent, 20, 1, 0);
  ASSERT_FALSE(rows.empty());
  EXPECT_EQ(rows[0].representation, "nor f");
  EXPECT_GT(rows[0].slowness, 0);
}

// `lesson viz` on a NOR run: the maze and NOR's 2-D f side by side, as for LESSON's phi.
TEST(Nor, VizDrawsItsRolloutInF) {
  const auto d = test::fresh_dir("nor_viz");
  test::run(nor_run(60 * 4), d);
  exp::VizOptions o;
  o.out = d / "viz.png";
  o.width = 800;
  o.height = 300;
  const auto drawn = exp::draw_rollout(d, o);
  EXPECT_EQ(drawn.note, "");
  EXPECT_EQ(test::png_size(o.out), std::make_pair(800, 300));
  std::filesystem::remove_all(d);
}

// nor.random_episodes: meta actions uniform in the box (NChain's Fig. 2b), then the actor's. With
// no meta noise, the untrained actor's goals are near 0 (final layer U(+-0.003)).
TEST(Nor, RandomEpisodesDrawUniformMetaActionsThenTheActorsOwn) {
  baselines::Nor agent(nor_run(100000, {"nor.random_episodes=1", "nor.high_noise=0", "nor.initial_episodes=5"}));
  const double random = agent.train_episode().get("delta_norm"), acted = agent.train_episode().get("delta_norm");
  EXPECT_GT(random, 3.0);  // a uniform 2-D draw in +-10 averages 7.65
  EXPECT_LT(acted, 0.5);
}

// The far term pairs each prediction with the previous row's target, so the meta batch must come
// in random order. In Floyd's order the first updates (a buffer barely larger than the batch) pair
// consecutive meta-transitions; far then averages above 1, and p = f + Psi runs off along the
// flat linear-Huber landscape: the close term grew to ~490 by episode 20 of this run (NOR's 2-D
// goals from its own noisy actor; the preset's 1-D random goals happen not to show it), and to
// thousands on Point Maze, while f stayed within a unit.
TEST(Nor, PredictionStaysNearItsTargetsFromTheFirstUpdates) {
  exp::PresetRequest r;
  r.preset = "nchain";
  r.seed = 0;
  r.steps = 100000;
  r.sets = {"phi.method=nor", "run.learner_threads=1", "nor.dim=2", "nor.random_episodes=0"};
  baselines::Nor agent(exp::resolve_config(r));
  double close = 0;
  int updated = 0;
  for (int e = 0; e < 20; ++e) {
    const hrl::EpisodeStats st = agent.train_episode();
    if (st.get("phi_updates") > 0) close = st.get("phi_slowness"), ++updated;
  }
  ASSERT_GE(updated, 5);
  EXPECT_LT(close, 20);
}

// With run.learner_threads = 2 the representation's update runs beside the low level's: every
// parameter, optimizer state, buffer and stream is still the same bit for bit.
TEST(Nor, LearnerThreadsDoNotChangeTheRun) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: no second thread to compare";
  baselines::Nor one(nor_run(100000, {"run.learner_threads=1"})), two(nor_run(100000, {"run.learner_threads=2"}));
  ASSERT_FALSE(one.has_worker());
  ASSERT_TRUE(two.has_worker());
  const hrl::EpisodeStats last = test::expect_same_run(one, two, 6, "nor");
  EXPECT_GT(last.get("phi_updates"), 0);
  EXPECT_GT(last.get("high_updates"), 0);  // the off-policy correction's split ran too
}

TEST(Nor, SameSeedSameRunAndAResumeContinuesExactly) {
  const io::Archive ca = test::expect_resume_continues_exactly(nor_run(60 * 9), nor_run(60 * 9, {}, 2), "nor");
  EXPECT_TRUE(ca.has("nor.meta_replay.data") && ca.has("nor.repr.memory.rows"));
}

}  // namespace
}  // namespace lesson
