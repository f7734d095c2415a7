// EMI (baselines.md 5): its loss terms against hand-computed values, that its model learns
// linear dynamics (a sign or gradient error does not), that the bonus it adds is eta times the
// normalised prediction error, and that `--method emi` runs and resumes as every method does.
#include "lesson/baselines/emi.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lesson/baselines/flat_sac.h"
#include "lesson/exp/methods.h"
#include "lesson/io/archive.h"
#include "run_util.h"

namespace lesson {
namespace {

using baselines::Emi;
using test::comparable;
using test::fresh_dir;
using test::run;
using test::small;

torch::Tensor rows(std::vector<std::vector<float>> v) {
  const int64_t n = static_cast<int64_t>(v.size()), d = static_cast<int64_t>(v[0].size());
  torch::Tensor t = torch::empty({n, d});
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < d; ++j) t[i][j] = v[i][j];
  return t;
}

TEST(Emi, JensenShannonLossIsMeanSoftplusOfMinusJointPlusMeanSoftplusOfMarginal) {
  // softplus(0) = ln 2, softplus(-1) = ln(1 + e^-1) = 0.3132617
  const double sp0 = std::log(2.0), sp1 = std::log1p(std::exp(-1.0));
  const auto l = baselines::jsd_mi_loss(rows({{0}, {1}}), rows({{0}, {-1}}));
  EXPECT_NEAR(l.item<double>(), (sp0 + sp1) / 2 + (sp0 + sp1) / 2, 1e-6);
  // A discriminator that tells the two apart well drives it towards 0.
  EXPECT_LT(baselines::jsd_mi_loss(rows({{20}, {20}}), rows({{-20}, {-20}})).item<double>(), 1e-8);
}

TEST(Emi, PriorKlUsesTheBatchMeanAndUnbiasedCovariance) {
  // Rows (+-1, 0), (0, +-2): mean 0, covariance diag(2/3, 8/3) (divided by n - 1 = 3).
  const auto x = rows({{1, 0}, {-1, 0}, {0, 2}, {0, -2}});
  const double expected = 0.5 * (2.0 / 3 + 8.0 / 3 - 2 - std::log(2.0 / 3) - std::log(8.0 / 3));
  EXPECT_NEAR(baselines::gaussian_prior_kl(x).item<double>(), expected, 1e-5);
  // Shifting every row by (1, 0) adds |mu|^2 / 2.
  EXPECT_NEAR(baselines::gaussian_prior_kl(x + rows({{1, 0}})).item<double>(), expected + 0.5, 1e-5);
  // A standard normal's own statistics: KL 0 (here exactly: mean 0, covariance I).
  const auto iso = rows({{1, 1}, {-1, -1}, {1, -1}, {-1, 1}}) * std::sqrt(0.75);
  EXPECT_NEAR(baselines::gaussian_prior_kl(iso).item<double>(), 0.0, 1e-5);
}

TEST(Emi, LossIsTheWeightedSumOfItsTerms) {
  const auto phi_s = rows({{0, 0}, {1, 1}}), phi_next = rows({{1, 0}, {1, 3}});
  const auto psi = rows({{1, 0}, {0, 1}}), err = rows({{0, 0.5}, {0, 0}});
  // residuals (0, -0.5) and (0, 1): mean squared norm (0.25 + 1) / 2; e: 0.25 / 2.
  const baselines::EmiWeights w{.error = 10, .action_mi = 2, .obs_mi = 3, .kl = 5};
  const auto l = baselines::emi_loss(phi_s, phi_next, psi, err, rows({{0}, {0}}), rows({{0}, {0}}),
                                     rows({{1}, {1}}), rows({{-1}, {-1}}), w);
  EXPECT_NEAR(l.residual.item<double>(), 0.625, 1e-6);
  EXPECT_NEAR(l.error.item<double>(), 0.125, 1e-6);
  EXPECT_NEAR(l.action_mi.item<double>(), 2 * std::log(2.0), 1e-6);
  EXPECT_NEAR(l.obs_mi.item<double>(), 2 * std::log1p(std::exp(-1.0)), 1e-6);
  const double kl = baselines::gaussian_prior_kl(psi).item<double>();
  EXPECT_NEAR(l.total.item<double>(),
              0.625 + 10 * 0.125 + 2 * l.action_mi.item<double>() + 3 * l.obs_mi.item<double>() + 5 * kl,
              1e-5);
  // The marginal partner of row b is row b + B/2.
  EXPECT_TRUE(baselines::half_rotated(rows({{0}, {1}, {2}, {3}})).equal(rows({{2}, {3}, {0}, {1}})));
}

TEST(Emi, RunningMomentsArePopulationMeanAndStd) {
  baselines::RunningMoments m;
  EXPECT_EQ(m.std(), 1.0);  // nothing seen: no scaling
  for (double x : {1.0, 2.0, 3.0, 4.0}) m.add(x);
  EXPECT_DOUBLE_EQ(m.mean, 2.5);
  EXPECT_NEAR(m.std(), std::sqrt(1.25), 1e-12);
}

baselines::EmiConfig tiny_emi() {
  baselines::EmiConfig c;
  c.phi_hidden = {32};
  c.psi_hidden = {32};
  c.error_hidden = {32};
  c.critic_hidden = {32};
  c.batch = 128;
  return c;
}

// s' = s + 0.5 a in 2-D, stored as x = s + G with G = 0.
rl::TransitionReplay linear_dynamics(int n, Rng& rng) {
  rl::TransitionReplay replay(n, 4, 2);
  for (int i = 0; i < n; ++i) {
    const float s0 = static_cast<float>(rng.uniform(-3, 3)), s1 = static_cast<float>(rng.uniform(-3, 3));
    const float a0 = static_cast<float>(rng.uniform(-1, 1)), a1 = static_cast<float>(rng.uniform(-1, 1));
    const std::vector<float> x{s0, s1, 0, 0}, a{a0, a1}, next{s0 + 0.5f * a0, s1 + 0.5f * a1, 0, 0};
    replay.push(x, a, 0.f, next, 1.f);
  }
  return replay;
}

// The learning check: on linear dynamics, 600 updates make the prediction error of true
// transitions far smaller than that of the same transitions with s' from another row.
TEST(Emi, LearnsLinearDynamicsSoTrueTransitionsEarnLessBonus) {
  Rng rng(7), init(8);
  const rl::TransitionReplay replay = linear_dynamics(2000, rng);
  Emi emi(2, 2, 1.0, tiny_emi(), init);
  rl::TransitionReplay::Batch b;
  replay.sample(512, rng, b);
  auto s = torch::from_blob(b.obs.data(), {512, 4}).narrow(1, 0, 2).contiguous();
  auto a = torch::from_blob(b.action.data(), {512, 2});
  auto next = torch::from_blob(b.next_obs.data(), {512, 4}).narrow(1, 0, 2).contiguous();
  const auto shuffled = baselines::half_rotated(next);
  auto bonus_ratio = [&] {
    return emi.intrinsic(s, a, next, {}).mean().item<double>() /
           emi.intrinsic(s, a, shuffled, {}).mean().item<double>();
  };
  const double before = emi.loss(s, a, next).total.item<double>(), ratio_before = bonus_ratio();
  double first = 0, last = 0;
  for (int i = 0; i < 600; ++i) {
    const double l = emi.learn(replay, rng).loss;
    if (i < 50) first += l / 50;
    if (i >= 550) last += l / 50;
  }
  const double after = emi.loss(s, a, next).total.item<double>(), ratio_after = bonus_ratio();
  std::printf("loss %.3f -> %.3f (first/last 50 updates %.3f -> %.3f); bonus true/shuffled %.3f -> %.3f\n",
              before, after, first, last, ratio_before, ratio_after);
  EXPECT_LT(last, 0.5 * first);
  EXPECT_LT(ratio_after, 0.2);
  EXPECT_LT(ratio_after, 0.5 * ratio_before);
}

TEST(Emi, BonusIsEtaTimesTheErrorOverItsRunningStd) {
  Rng rng(3), init(4);
  const rl::TransitionReplay replay = linear_dynamics(300, rng);
  baselines::EmiConfig c = tiny_emi();
  c.eta = 0.5;
  Emi emi(2, 2, 1.0, c, init);
  rl::TransitionReplay::Batch b;
  replay.sample(64, rng, b);
  const std::vector<float> env_reward = b.reward;
  auto s = torch::from_blob(b.obs.data(), {64, 4}).narrow(1, 0, 2).contiguous();
  auto a = torch::from_blob(b.action.data(), {64, 2});
  auto next = torch::from_blob(b.next_obs.data(), {64, 4}).narrow(1, 0, 2).contiguous();
  const torch::Tensor r = emi.intrinsic(s, a, next, {}).clone();
  const double mean_bonus = emi.reshape(b, 64, replay, rng);
  const double std = emi.moments().std();
  EXPECT_NEAR(std, r.std(/*unbiased=*/false).item<double>(), 1e-4 * std);
  double sum = 0;
  for (int i = 0; i < 64; ++i) {
    EXPECT_NEAR(b.reward[i] - env_reward[i], 0.5 * r[i].item<double>() / std, 1e-5) << i;
    sum += b.reward[i] - env_reward[i];
  }
  EXPECT_NEAR(mean_bonus, sum / 64, 1e-5);
  EXPECT_GT(mean_bonus, 0);  // a squared error: never negative
}

hrl::TrainConfig emi_run(long steps, std::vector<std::string> sets = {}, uint64_t seed = 1,
                        const std::string& preset = "point-maze") {
  sets.insert(sets.begin(), {"phi.method=emi", "flat.batch=32", "flat.random_steps=150", "emi.batch=64",
                             "emi.phi_hidden=16", "emi.psi_hidden=16", "emi.error_hidden=16",
                             "emi.critic_hidden=16"});
  return small(preset, steps, sets, seed);
}

TEST(Emi, IsFlatSacWithTheBonusAndUpdatesOncePerStep) {
  auto agent = exp::make_agent(emi_run(100000, {"env.max_episode_steps=60"}));
  auto* flat = dynamic_cast<baselines::FlatSac*>(agent.get());
  ASSERT_NE(flat, nullptr);
  ASSERT_NE(dynamic_cast<Emi*>(flat->bonus()), nullptr);
  const hrl::EpisodeStats first = agent->train_episode();
  // Its model learns at each step once 64 transitions are stored: none in the first 60 steps.
  EXPECT_EQ(first.get("phi_updates"), 0);
  EXPECT_TRUE(std::isnan(first.get("phi_loss")));
  EXPECT_GT(first.get("intrinsic_reward"), 0);  // SAC updates from step 33 on, with the bonus
  const hrl::EpisodeStats second = agent->train_episode();
  EXPECT_EQ(second.get("phi_updates"), 120 - 64);  // global steps 64-119, each with 64+ stored
  EXPECT_TRUE(std::isfinite(second.get("phi_loss")));
  EXPECT_GT(second.get("intrinsic_reward"), 0);
  // Its phi is the run's representation for `lesson slowness`; plain SAC has none.
  ASSERT_NE(agent->representation(), nullptr);
  EXPECT_EQ(agent->representation()->name(), "emi phi");
  auto sac = exp::make_agent(small("point-maze", 1000, {"phi.method=sac"}));
  EXPECT_EQ(dynamic_cast<baselines::FlatSac*>(sac.get())->bonus(), nullptr);
  EXPECT_EQ(sac->representation(), nullptr);
}

// Flat SAC and EMI on the Ant's images task (unit actions scaled by 16 at the env).
TEST(Emi, FlatSacAndEmiRunOnAnImagesTask) {
  for (const char* method : {"sac", "emi"}) {
    baselines::FlatSac agent(
        emi_run(100000, {std::string("phi.method=") + method, "env.max_episode_steps=60"}, 1, "ant-maze-img"),
        std::string(method) == "emi" ? &baselines::make_emi : nullptr);
    const hrl::EpisodeStats st = test::expect_runs_on_images(agent, 4, method);
    EXPECT_EQ(st.get("phi_updates") > 0, std::string(method) == "emi") << method;
  }
}

TEST(Emi, SameSeedSameRunAndAResumeContinuesExactly) {
  for (const char* reward : {"residual", "diversity"}) {
    const std::vector<std::string> sets{"env.max_episode_steps=60", std::string("emi.reward=") + reward};
    const auto config = emi_run(60 * 9, sets);
    const auto a = fresh_dir("emi_a"), b = fresh_dir("emi_b"), c = fresh_dir("emi_c");
    run(config, a);
    run(emi_run(60 * 9, sets, 2), c);
    EXPECT_FALSE(run(config, b, 5).finished);  // killed after 5 episodes
    exp::TrainOptions o;
    o.out = b;
    o.resume = true;
    o.progress = false;
    EXPECT_TRUE(exp::train_run(hrl::TrainConfig{}, o).finished);
    EXPECT_EQ(comparable(a / "progress.csv"), comparable(b / "progress.csv")) << reward;
    EXPECT_EQ(comparable(a / "eval.csv"), comparable(b / "eval.csv")) << reward;
    EXPECT_NE(comparable(a / "progress.csv"), comparable(c / "progress.csv")) << reward;
    const io::Archive ca = io::Archive::load(exp::RunFiles{a}.latest());
    const io::Archive cb = io::Archive::load(exp::RunFiles{b}.latest());
    ASSERT_EQ(ca.keys(), cb.keys());
    EXPECT_TRUE(ca.has("bonus.params") && ca.has("bonus.moments") && ca.has("rng.bonus"));
    for (const auto& k : ca.keys()) EXPECT_EQ(ca.raw(k), cb.raw(k)) << reward << " " << k;
    for (const auto& d : {a, b, c}) std::filesystem::remove_all(d);
  }
}

}  // namespace
}  // namespace lesson
