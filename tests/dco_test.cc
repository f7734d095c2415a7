// Online DCO (baselines.md 4): both eigenfunction losses and their gradients against values
// worked by hand, the percentile thresholds, that training f on a chain orders the chain (the
// Fiedler vector's property), the SMDP target and epsilon schedule by hand, and the agent: its
// option schedule, termination and initiation rules, the cap, and a bit-identical resume.
#include "lesson/baselines/dco.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <thread>

#include "error_of.h"
#include "lesson/exp/analysis.h"
#include "lesson/exp/methods.h"
#include "lesson/io/archive.h"
#include "run_util.h"

namespace lesson {
namespace {

using baselines::Eigenfunction;


// B = 2: f = (1, 0), f(s') = (0, 0), f(s~) = (0.5, 1), beta = 2, delta = 0.05.
TEST(DcoLoss, PaperFormAndItsGradientByHand) {
  torch::Tensor f = test::column({1, 0}).requires_grad_(true), next = test::column({0, 0}).requires_grad_(true),
                other = test::column({0.5, 1}).requires_grad_(true);
  const auto l = baselines::eigen_loss_paper(f, next, other, 2.0, 0.05);
  // smoothness: 1/2 * mean(1, 0) = 0.25.
  EXPECT_NEAR(l.smoothness.item<double>(), 0.25, 1e-6);
  // repulsion rows: (1 - .05)(.25 - .05) + 1 * .25 = 0.44; (0 - .05)(1 - .05) + 0 = -0.0475;
  // 2 * mean = 0.3925.
  EXPECT_NEAR(l.repulsion.item<double>(), 0.3925, 1e-6);
  EXPECT_NEAR(l.total.item<double>(), 0.6425, 1e-6);
  l.total.backward();
  // df: (f - f') / B + beta / B * (2 f (f~^2 - delta) + 2 f f~^2) = (0.5 + 0.4 + 0.5, 0).
  EXPECT_NEAR(f.grad()[0][0].item<double>(), 1.4, 1e-6);
  EXPECT_NEAR(f.grad()[1][0].item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(next.grad()[0][0].item<double>(), -0.5, 1e-6);
  // df~: beta / B * ((f^2 - delta) 2 f~ + f^2 2 f~) = (0.95 + 1, -0.05 * 2).
  EXPECT_NEAR(other.grad()[0][0].item<double>(), 1.95, 1e-6);
  EXPECT_NEAR(other.grad()[1][0].item<double>(), -0.1, 1e-6);
}

// The default form, on the same rows as the paper form above.
TEST(DcoLoss, LaplacianFormAndItsGradientByHand) {
  torch::Tensor f = test::column({1, 0}).requires_grad_(true), next = test::column({0, 0}).requires_grad_(true),
                other = test::column({0.5, 1}).requires_grad_(true);
  const auto l = baselines::eigen_loss_laplacian(f, next, other, 2.0, 0.05);
  EXPECT_NEAR(l.smoothness.item<double>(), 0.25, 1e-6);
  // repulsion rows: (1 - .05)(.25 - .05) + 2 * 1 * .5 = 1.19; (0 - .05)(1 - .05) + 0 = -0.0475;
  // 2 * mean = 1.1425.
  EXPECT_NEAR(l.repulsion.item<double>(), 1.1425, 1e-6);
  EXPECT_NEAR(l.total.item<double>(), 1.3925, 1e-6);
  l.total.backward();
  // df: (f - f') / B + beta / B * (2 f (f~^2 - delta) + 2 f~) = (0.5 + 0.4 + 1, 0 + 0 + 2).
  EXPECT_NEAR(f.grad()[0][0].item<double>(), 1.9, 1e-6);
  EXPECT_NEAR(f.grad()[1][0].item<double>(), 2.0, 1e-6);
  EXPECT_NEAR(next.grad()[0][0].item<double>(), -0.5, 1e-6);
  // df~: beta / B * (2 f~ (f^2 - delta) + 2 f) = (0.95 + 2, -0.1 + 0).
  EXPECT_NEAR(other.grad()[0][0].item<double>(), 2.95, 1e-6);
  EXPECT_NEAR(other.grad()[1][0].item<double>(), -0.1, 1e-6);
}

// B = 2: f = (1, 0), y = f(s') = (0, 0.5), beta = 2, delta = 0.05.
TEST(DcoLoss, CodeFormAndItsSemiGradientByHand) {
  torch::Tensor f = test::column({1, 0}).requires_grad_(true), y = test::column({0, 0.5}).requires_grad_(true);
  const auto l = baselines::eigen_loss_code(f, y, 2.0, 0.05);
  // MSE: (1 + 0.25) / 2.
  EXPECT_NEAR(l.smoothness.item<double>(), 0.625, 1e-6);
  // 2 * [mean(.95 * -.05, -.05 * .45) + mean(0, 0) + mean(1, -.5)] = 2 * (-0.035 + 0 + 0.25).
  EXPECT_NEAR(l.repulsion.item<double>(), 0.43, 1e-6);
  EXPECT_NEAR(l.total.item<double>(), 1.055, 1e-6);
  l.total.backward();
  // df: 2 (f - y) / B + beta / B * ((y - delta) + 2 f y^2 + 1) = (1 + 0.95, -0.5 + 1.45).
  EXPECT_NEAR(f.grad()[0][0].item<double>(), 1.95, 1e-6);
  EXPECT_NEAR(f.grad()[1][0].item<double>(), 0.95, 1e-6);
  EXPECT_FALSE(y.grad().defined());  // y enters as a constant
}

TEST(DcoEigen, ThresholdsAreThePercentiles) {
  std::vector<float> v(100);
  std::iota(v.begin(), v.end(), 0.f);
  std::reverse(v.begin(), v.end());
  EXPECT_EQ(baselines::sorted_quantile(v, 0.1), 10.f);
  EXPECT_EQ(baselines::sorted_quantile(v, 0.9), 90.f);
  EXPECT_EQ(baselines::sorted_quantile(v, 1.0), 99.f);  // clipped to the last
  EXPECT_EQ(baselines::sorted_quantile(v, 0.0), 0.f);
  // On an (untrained) f over 1000 random states: exactly 100 lie in the termination set.
  Rng init(1), rng(2);
  Eigenfunction f(3, {}, init);
  std::vector<float> states(3000);
  for (float& x : states) x = static_cast<float>(rng.uniform(-1, 1));
  f.set_thresholds(states);
  std::vector<float> values(1000);
  f.encode(states.data(), 1000, values.data());
  int below = 0, above = 0;
  for (int i = 0; i < 1000; ++i) {
    below += f.terminal(values[i]);
    above += values[i] > f.upper();
    EXPECT_NEAR(f.value(states.data() + 3 * i), values[i], 1e-5);  // the raw pass agrees
  }
  EXPECT_EQ(below, 100);
  EXPECT_EQ(above, 99);  // the 90th percentile itself is not above it
  EXPECT_LT(f.lower(), f.upper());
}

// Spearman's rank correlation of f along positions 0..n-1.
double spearman(const std::vector<float>& f) {
  const int n = static_cast<int>(f.size());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return f[a] < f[b]; });
  std::vector<double> rank(n);
  for (int r = 0; r < n; ++r) rank[order[r]] = r;
  double d2 = 0;
  for (int i = 0; i < n; ++i) d2 += (rank[i] - i) * (rank[i] - i);
  return 1 - 6 * d2 / (static_cast<double>(n) * (static_cast<double>(n) * n - 1));
}

// A random walk on a chain of 11 states (x in [-1, 1], and a second, irrelevant, noise
// feature): transitions between neighbours.
std::vector<float> chain_f(const std::string& loss, int seed, double* spread) {
  const int n = 11;
  Rng rng(seed), init(seed + 100);
  std::vector<float> s, next;
  int k = n / 2;
  auto state = [&](int i, std::vector<float>& out) {
    out.push_back(static_cast<float>(2.0 * i / (n - 1) - 1));
    out.push_back(static_cast<float>(rng.uniform(-0.1, 0.1)));
  };
  for (int t = 0; t < 5000; ++t) {
    const int j = std::clamp(k + (rng.uniform() < 0.5 ? -1 : 1), 0, n - 1);
    state(k, s);
    state(j, next);
    k = j;
  }
  baselines::EigenConfig cfg;
  cfg.loss = loss;
  cfg.batches = 600;
  Eigenfunction f(2, cfg, init);
  f.train(s, next, rng);
  std::vector<float> probe, values(n);
  for (int i = 0; i < n; ++i) probe.insert(probe.end(), {static_cast<float>(2.0 * i / (n - 1) - 1), 0.f});
  f.encode(probe.data(), n, values.data());
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  *spread = *hi - *lo;
  return values;
}

// The Fiedler vector of a path graph is monotone along the path: the default (laplacian) form
// orders the chain. The paper form of baselines.md 4.2 collapses to the constant +-sqrt(delta / 2) that
// minimises it (dco_eigenfunction.h); this pins that finding.
TEST(DcoEigen, TrainedOnAChainItOrdersTheChain) {
  for (int seed : {1, 2, 3}) {
    double spread = 0;
    const std::vector<float> f = chain_f("laplacian", seed, &spread);
    const double rho = spearman(f);
    std::printf("laplacian seed %d: spearman %.3f, spread of f %.4f (f(-1) %.4f, f(0) %.4f, f(1) %.4f)\n", seed,
                rho, spread, f.front(), f[5], f.back());
    EXPECT_GE(std::abs(rho), 0.9) << seed;
    EXPECT_GT(spread, 0.2) << seed;
  }
  double spread = 0;
  const std::vector<float> f = chain_f("paper", 1, &spread);
  std::printf("paper: spearman %.3f, spread of f %.4f, f(0) %.4f\n", spearman(f), spread, f[5]);
  EXPECT_LT(spread, 0.01);
  EXPECT_NEAR(std::abs(f[5]), std::sqrt(0.05 / 2), 0.01);
}

TEST(DcoSchedule, SmdpTargetAndEpsilonByHand) {
  const auto reward = torch::tensor({1.f, 2.f, 3.f}), steps = torch::tensor({1.f, 3.f, 2.f}),
             mask = torch::tensor({1.f, 1.f, 0.f});
  const auto q = torch::tensor({1.f, 5.f, 2.f, 4.f, 0.f, 10.f, 7.f, 7.f, 7.f}).view({3, 3});
  const auto applicable = torch::tensor({true, false, true, true, true, false, true, true, true}).view({3, 3});
  const auto y = baselines::smdp_target(reward, steps, mask, q, applicable, 0.9);
  // 1 + 0.9 * max(1, 2) (5 not applicable); 2 + 0.9^3 * max(4, 0) (10 not applicable); 3 (done).
  EXPECT_NEAR(y[0].item<double>(), 2.8, 1e-6);
  EXPECT_NEAR(y[1].item<double>(), 2 + 0.729 * 4, 1e-5);
  EXPECT_NEAR(y[2].item<double>(), 3.0, 1e-6);
  EXPECT_DOUBLE_EQ(baselines::option_epsilon(0, 1.0, 0.1, 1'000'000), 1.0);
  EXPECT_NEAR(baselines::option_epsilon(500'000, 1.0, 0.1, 1'000'000), 0.55, 1e-12);
  EXPECT_DOUBLE_EQ(baselines::option_epsilon(3'000'000, 1.0, 0.1, 1'000'000), 0.1);
}

// ---- the agent -----------------------------------------------------------------------------

hrl::TrainConfig dco_run(long steps, std::vector<std::string> sets = {}, uint64_t seed = 1,
                        const std::string& preset = "point-maze") {
  sets.insert(sets.begin(),
              {"phi.method=dco", "flat.batch=32", "flat.random_steps=100", "env.max_episode_steps=60",
               "dco.num_options=2", "dco.first_option_steps=100", "dco.option_every_steps=150",
               "dco.max_option_steps=8", "dco.f_hidden=16,16", "dco.f_batches=40", "dco.f_batch=32",
               "dco.f_window=500", "dco.threshold_states=200", "dco.option_hidden=16,16", "dco.option_batch=32",
               "dco.option_update_every=2", "dco.option_initial_updates=5", "dco.high_hidden=16,16",
               "dco.high_batch=16", "dco.epsilon_steps=600"});
  return test::small(preset, steps, sets, seed);
}

// A second learner thread (the primitive SAC's Q2 share there) changes nothing: the runs agree
// on every column of every episode, through the options' creation, and on every checkpoint entry.
TEST(Dco, LearnerThreadsDoNotChangeTheRun) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: nothing to compare";
  baselines::Dco one(dco_run(100000, {"run.learner_threads=1"})), two(dco_run(100000, {"run.learner_threads=2"}));
  ASSERT_TRUE(two.has_worker());
  test::expect_same_run(one, two, 6, "dco threads");
  EXPECT_EQ(one.options_created(), 2);
}

TEST(Dco, IsMadeForItsMethodNameAndBadValuesNameTheirKey) {
  EXPECT_NE(dynamic_cast<baselines::Dco*>(exp::make_agent(dco_run(1000)).get()), nullptr);
  auto e = test::error_of([] { baselines::Dco agent(dco_run(1000, {"dco.high_buffer=8"})); });
  EXPECT_NE(e.find("dco.high_batch"), std::string::npos) << e;
  e = test::error_of([] { dco_run(1000, {"dco.f_loss=spectral"}); });
  EXPECT_NE(e.find("dco.f_loss"), std::string::npos) << e;
  e = test::error_of([] { dco_run(1000, {"dco.max_option_steps=0"}); });
  EXPECT_NE(e.find("dco.max_option_steps"), std::string::npos) << e;
  // What is read from the shared replay must fit in it, or it would be cut short unseen.
  for (const std::string key : {"f_window", "option_batch", "threshold_states"}) {
    e = test::error_of([&] { baselines::Dco agent(dco_run(1000, {"flat.buffer_size=400", "dco.f_window=300", "dco." + key + "=450"})); });
    EXPECT_NE(e.find("dco." + key + " = 450 must fit in the shared replay (flat.buffer_size = 400)"), std::string::npos)
        << e;
  }
}

TEST(Dco, RunsOnAnImagesTask) {
  baselines::Dco agent(dco_run(100000, {}, 1, "ant-maze-img"));
  const hrl::EpisodeStats st = test::expect_runs_on_images(agent, 5, "dco");
  EXPECT_EQ(agent.options_created(), 2);  // at 100 and 250 of its 300 steps
  EXPECT_GT(st.get("high_updates"), 0);
}

// Options appear at 100 and 250 env steps (and no third: num_options = 2); phi_* report the f
// training of the episode that made one.
TEST(Dco, CreatesOptionsOnScheduleAndNoMore) {
  baselines::Dco agent(dco_run(100000));
  EXPECT_EQ(agent.creation_step(1), 100);
  EXPECT_EQ(agent.creation_step(2), 250);
  EXPECT_EQ(agent.representation(), nullptr);  // no f yet
  for (int e = 0; e < 8; ++e) {
    const long before = agent.env_steps();
    const int had = agent.options_created();
    const hrl::EpisodeStats st = agent.train_episode();
    int expected = 0;
    for (int i = 1; i <= 2; ++i) expected += agent.env_steps() >= agent.creation_step(i);
    EXPECT_EQ(agent.options_created(), expected) << "after " << agent.env_steps() << " steps";
    const bool made = agent.options_created() > had;
    EXPECT_EQ(st.get("phi_updates"), made ? 40 * (agent.options_created() - had) : 0) << e;
    EXPECT_EQ(std::isfinite(st.get("phi_loss")), made) << e;
    if (made) {
      EXPECT_LT(before, agent.creation_step(agent.options_created()));
    }
    EXPECT_GT(st.get("low_updates"), 0);
    if (agent.env_steps() > 120) {
      EXPECT_GT(st.get("high_updates"), 0);
    }
  }
  EXPECT_EQ(agent.options_created(), 2);
  ASSERT_NE(agent.representation(), nullptr);
  EXPECT_EQ(agent.representation()->dim(), 2);
  const auto rows = exp::slowness_table(agent, 20, 1, 0);
  EXPECT_EQ(rows[0].representation, "dco f");
}

// The rules: o0 always applicable and one step long; a covering option applicable exactly outside
// its termination set, ending inside it or at the cap; uncreated options never applicable. In the
// option replay: o0 rows last one step, covering rows at most the cap.
TEST(Dco, OptionsEndInTheirTerminationSetOrAtTheCap) {
  baselines::Dco agent(dco_run(100000, {"dco.num_options=3", "dco.option_every_steps=100000"}));
  for (int e = 0; e < 6; ++e) agent.train_episode();
  ASSERT_EQ(agent.options_created(), 1);
  const int obs_dim = static_cast<int>(agent.train_env().spec().observation.dim());
  rl::TransitionReplay::Batch all;
  Rng rng(5);
  const int n = agent.replay().size();
  agent.replay().sample(n, rng, all);
  int terminal = 0;
  for (int r = 0; r < n; ++r) {
    const std::span<const float> s(all.obs.data() + static_cast<size_t>(r) * (obs_dim + 2), obs_dim);
    const Eigenfunction& f = agent.eigenfunction(1);
    const bool in_set = f.value(s.data()) < f.lower();
    terminal += in_set;
    EXPECT_TRUE(agent.applicable(0, s));
    EXPECT_EQ(agent.applicable(1, s), !in_set);
    EXPECT_FALSE(agent.applicable(2, s));
    EXPECT_TRUE(agent.option_ends(0, 1, s));
    EXPECT_EQ(agent.option_ends(1, 3, s), in_set);
    EXPECT_TRUE(agent.option_ends(1, 8, s));  // the cap
  }
  EXPECT_GT(terminal, 0);
  EXPECT_LT(terminal, n);
  baselines::OptionReplay::Batch rows;
  const int m = agent.option_replay().size();
  agent.option_replay().sample(m, rng, rows);
  int covering = 0;
  for (int r = 0; r < m; ++r) {
    const int option = static_cast<int>(rows.option[r]);
    ASSERT_GE(option, 0);
    ASSERT_LE(option, 1);
    if (option == 0) {
      EXPECT_EQ(rows.steps[r], 1.f);
      continue;
    }
    ++covering;
    EXPECT_LE(rows.steps[r], 8.f);
  }
  EXPECT_GT(covering, 0);
  // The covering option's reward on a batch: f(s) - f(s'), mask 0 where s' is in its set.
  std::vector<float> s, next, reward, mask;
  agent.option_rewards(1, all, n, s, next, reward, mask);
  const Eigenfunction& f = agent.eigenfunction(1);
  for (int r = 0; r < n; r += 7) {
    const float fs = f.value(s.data() + r * obs_dim), fn = f.value(next.data() + r * obs_dim);
    EXPECT_NEAR(reward[r], fs - fn, 1e-5);
    EXPECT_EQ(mask[r], fn < f.lower() ? 0.f : 1.f);
  }
  // The greedy policy runs the same rules.
  const auto eval = agent.evaluate_success(agent.test_env(), 2);
  EXPECT_TRUE(std::isfinite(eval.final_distance));
}

// Killed after 5 episodes: the last checkpoint is the evaluation after episode 3 (240 steps, one
// option made); the resumed run makes the second.
TEST(Dco, SameSeedSameRunAndAResumeContinuesExactly) {
  const io::Archive ca = test::expect_resume_continues_exactly(dco_run(60 * 9), dco_run(60 * 9, {}, 2), "dco");
  EXPECT_TRUE(ca.has("dco.option2.f.thresholds") && ca.has("dco.option_replay.data") && ca.has("dco.high.adam.m"));
}

}  // namespace
}  // namespace lesson
