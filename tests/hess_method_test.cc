// HESS as a method of the hierarchical trainer (phi.method = hess): phi's stability term
// against its hand value, the count-based choice on a constructed buffer, count_prob and the
// phi freeze over episodes, and the trainer's new state through checkpoints and threads.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "run_util.h"

#include "lesson/exp/analysis.h"
#include "lesson/exp/methods.h"
#include "lesson/io/csv.h"
#include "lesson/exp/run.h"
#include "lesson/exp/run_log.h"
#include "lesson/hrl/trainer.h"
#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/rl/replay.h"
#include "lesson/subgoal/fixed_features.h"
#include "lesson/subgoal/hess_explore.h"
#include "lesson/subgoal/hess_phi.h"
#include "lesson/subgoal/slowness.h"

namespace lesson {
namespace {

using V = std::vector<float>;

// Two triplets and two stability states of 3-d observations.
struct PhiBatch {
  rl::EpisodeReplay::TripletBatch triplets{{0.1f, 0.2f, 0.3f, -0.5f, 0.4f, 0.0f},
                                           {0.2f, 0.1f, 0.3f, -0.4f, 0.5f, 0.1f},
                                           {1.0f, -1.0f, 0.5f, 0.9f, 0.9f, -0.9f}};
  V stable_obs{0.3f, -0.2f, 0.7f, 0.0f, 0.6f, -0.3f};
  V target{0.5f, -0.5f, 0.25f, 1.0f};
};

TEST(HessPhi, StabilityTermHasItsHandValueAndBothPassesTakeTheSameStep) {
  const subgoal::SlownessConfig config{.hidden = {8}, .dim = 2, .batch = 2, .c = 2};
  const PhiBatch batch;
  for (double weight : {0.0, 0.1}) {
    Rng r1(3), r2(3);
    subgoal::Slowness autograd(3, config, r1), raw(3, config, r2);
    raw.use_raw(true);
    // The hand value, from phi before the step: mean over states and dims of (phi - target)^2,
    // and each triplet's mean-squared slowness plus its hinge.
    V phi_stable(4), a(4), p(4), n(4);
    autograd.encode(batch.stable_obs.data(), 2, phi_stable.data());
    autograd.encode(batch.triplets.anchor.data(), 2, a.data());
    autograd.encode(batch.triplets.positive.data(), 2, p.data());
    autograd.encode(batch.triplets.negative.data(), 2, n.data());
    double stable = 0;
    for (int i = 0; i < 4; ++i) stable += std::pow(phi_stable[i] - batch.target[i], 2);
    stable /= 4;
    V each(2);
    for (int i = 0; i < 2; ++i) {
      const double near = (std::pow(a[2 * i] - p[2 * i], 2) + std::pow(a[2 * i + 1] - p[2 * i + 1], 2)) / 2;
      const double far = (std::pow(a[2 * i] - n[2 * i], 2) + std::pow(a[2 * i + 1] - n[2 * i + 1], 2)) / 2;
      each[i] = static_cast<float>(near + std::max(0.0, 1 - far));
    }
    V got_a(2), got_b(2);
    const auto ua = autograd.learn_on(batch.triplets, 2, batch.stable_obs.data(), batch.target.data(), 2, weight,
                                      got_a.data());
    const auto ub =
        raw.learn_on(batch.triplets, 2, batch.stable_obs.data(), batch.target.data(), 2, weight, got_b.data());
    EXPECT_NEAR(ua.stable, weight > 0 ? stable : 0.0, 1e-6) << weight;
    EXPECT_NEAR(ub.stable, ua.stable, 1e-6) << weight;
    EXPECT_NEAR(ua.loss, (each[0] + each[1]) / 2 + weight * ua.stable, 1e-6) << weight;
    EXPECT_NEAR(ub.loss, ua.loss, 1e-6) << weight;
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(got_a[i], each[i], 1e-6);
      EXPECT_NEAR(got_b[i], each[i], 1e-6);
    }
  }
}

TEST(HessPhi, TheStabilityWeightPullsPhiTowardsItsTargetInBothPasses) {
  // Many steps on the stability term alone (triplets whose loss is 0: all three the same state,
  // far term inactive at margin 0) bring phi(s) to the target: the term's gradient, by hand and
  // by autograd. (A single Adam step is no test of the two gradients' agreement: its first step
  // is about lr times the sign of each gradient, so rounding flips the tiny ones.)
  for (bool raw : {false, true}) {
    const subgoal::SlownessConfig config{.hidden = {8}, .dim = 2, .lr = 1e-2, .batch = 1, .c = 2, .margin = 0};
    Rng rng(5);
    subgoal::Slowness phi(3, config, rng);
    phi.use_raw(raw);
    rl::EpisodeReplay::TripletBatch same{{0.f, 0.f, 0.f}, {0.f, 0.f, 0.f}, {0.f, 0.f, 0.f}};
    const V s{0.3f, -0.2f, 0.7f}, target{2.0f, -1.0f};
    for (int i = 0; i < 2000; ++i) phi.learn_on(same, 1, s.data(), target.data(), 1, 1.0);
    V out(2);
    phi.encode(s.data(), 1, out.data());
    EXPECT_NEAR(out[0], 2.0, 1e-2) << raw;
    EXPECT_NEAR(out[1], -1.0, 1e-2) << raw;
  }
}

// A buffer whose episodes start at one 2-d point each and move by `step` in x per env step.
rl::EpisodeReplay still_episodes(const std::vector<V>& points, int T, float step = 0) {
  const rl::EpisodeLayout layout{.T = T, .obs_dim = 2, .goal_dim = 2, .act_dim = 1, .pos_dim = 2};
  rl::EpisodeReplay replay(8, layout);
  for (const V& point : points) {
    rl::Episode e;
    e.resize(layout);
    for (int t = 0; t <= T; ++t) {
      e.obs[2 * t] = point[0] + step * t;
      e.obs[2 * t + 1] = point[1];
    }
    replay.store(e);
  }
  return replay;
}

TEST(HessExploration, PicksTheBufferStateWhoseCellHasTheLowestFutureCount) {
  subgoal::hess::HessConfig config;
  config.start_explore = 0;
  config.candidates = 64;
  config.future_every = 1;
  config.potential_after = 1000;  // no potential, no push
  const int c = 2, T = 4;
  subgoal::CountExploration explore(config, c);
  const subgoal::FixedFeatures xy("xy", 2, {0, 1});
  const rl::EpisodeReplay replay = still_episodes({{1, 1}, {7, 1}}, T);
  for (int i = 0; i < 50; ++i) explore.visit(1, V{1, 1});  // cell (0, 0), much visited
  explore.visit(1, V{7, 1});                               // cell (2, 0), once
  explore.after_phi_round(1, replay, xy);
  // Each episode's boundary states t = 2, 4 lie in its one cell: N = (n + 0.99 n, n), and the
  // cell keeps the last writer's (N = n + 1) / (2 states + 1).
  EXPECT_NEAR(explore.future().get(V{1, 1}), (50.0 + 1) / 3, 1e-9);
  EXPECT_NEAR(explore.future().get(V{7, 1}), (1.0 + 1) / 3, 1e-9);
  EXPECT_EQ(explore.future().get(V{40, 40}), 1.0);  // no boundary state there
  Rng rng(1);
  V subgoal(2);
  ASSERT_TRUE(explore.choose(1, 0, V{4, 1}, replay, xy, rng, subgoal));  // count_prob starts at 1
  EXPECT_EQ(subgoal, (V{7, 1}));
  // The next decision writes the miss (phi(s) = (5, 1), 2 short) into the subgoal's cell.
  explore.choose(1, 2, V{5, 1}, replay, xy, rng, subgoal);
  EXPECT_NEAR(explore.potential().get(V{7, 1}), 2.0, 1e-6);
  // Beyond the radius of every state: the first candidate, wherever it is.
  config.radius = 1;
  subgoal::CountExploration far(config, c);
  ASSERT_TRUE(far.choose(1, 0, V{4, 1}, replay, xy, rng, subgoal));
  EXPECT_TRUE(subgoal == (V{1, 1}) || subgoal == (V{7, 1}));
  // Not before start_explore.
  config.start_explore = 100;
  subgoal::CountExploration early(config, c);
  EXPECT_FALSE(early.choose(100, 0, V{4, 1}, replay, xy, rng, subgoal));
}

TEST(HessExploration, CountProbFollowsTheTrainingSuccessAndTheMissRuleFreezesPhi) {
  subgoal::hess::HessConfig config;  // success_every 50, start_explore 100, freeze below 100
  subgoal::CountExploration explore(config, 50);
  EXPECT_EQ(explore.choice_probability(), 1.0);
  for (long e = 0; e <= 50; ++e) explore.episode_done(e, e >= 1 && e <= 5);  // 5 of 50
  EXPECT_NEAR(explore.choice_probability(), subgoal::hess::count_probability(0.1), 1e-12);
  EXPECT_NEAR(explore.choice_probability(), 0.2689, 1e-4);
  for (long e = 51; e <= 100; ++e) explore.episode_done(e, false);
  EXPECT_NEAR(explore.choice_probability(), 0.7311, 1e-4);
  EXPECT_FALSE(explore.freezes_phi());  // episode 100: not past start_explore
  for (long e = 101; e <= 150; ++e) explore.episode_done(e, false);
  EXPECT_TRUE(explore.freezes_phi());  // no count-based subgoal missed by anything: sum 0 < 100
  config.freeze_distance = 0;
  subgoal::CountExploration never(config, 50);
  for (long e = 0; e <= 150; ++e) never.episode_done(e, false);
  EXPECT_FALSE(never.freezes_phi());
}

TEST(HessPhi, RoundsTrainEveryNthEpisodeAndRefreshTheDrawnPriorities) {
  subgoal::hess::HessConfig config;
  config.round_every = 2;
  config.round_steps = 5;
  const subgoal::SlownessConfig s{.hidden = {8}, .dim = 2, .batch = 4, .c = 2};
  Rng init(2), rng(3);
  subgoal::StablePhi phi(2, s, config, /*start_episode=*/0, init);
  const rl::EpisodeReplay replay = still_episodes({{1, 1}, {7, 1}, {3, -2}}, 4, 0.5f);
  EXPECT_FALSE(phi.learn_after_episode(replay, 0, rng));  // not past start_episode
  EXPECT_FALSE(phi.learn_after_episode(replay, 3, rng));  // not a multiple of round_every
  const auto u = phi.learn_after_episode(replay, 2, rng);
  ASSERT_TRUE(u);
  EXPECT_EQ(u->steps, 5);
  EXPECT_EQ(u->stable, 0.0);  // the first round (episode <= round_every): no stability term
  // 8 slots x (T - c + 1 = 3) positions, 1 until a round draws them (only the 3 stored slots').
  ASSERT_EQ(phi.priorities().size(), 8u * 3);
  int redrawn = 0;
  for (size_t i = 0; i < phi.priorities().size(); ++i) {
    if (i >= 3 * 3) EXPECT_EQ(phi.priorities()[i], 1.f) << i;
    redrawn += phi.priorities()[i] != 1.f;
  }
  EXPECT_GT(redrawn, 0);
  const auto later = phi.learn_after_episode(replay, 4, rng);
  ASSERT_TRUE(later);
  EXPECT_GT(later->stable, 0.0);  // the second round holds phi near the first round's
}

// A short HESS run on the Point maze with every part due within a few episodes.
hrl::TrainConfig small_hess(int learner_threads, long steps = 100000, uint64_t seed = 1) {
  return test::small("point-maze", steps,
                     {"phi.method=hess", "env.max_episode_steps=100", "high.c=10", "phi.start_episode=0",
                      "high.random_episodes=2", "high.batch=16", "hess.round_every=2", "hess.round_steps=20",
                      "hess.start_explore=1", "hess.candidates=50", "hess.future_every=2", "hess.success_every=3",
                      "hess.potential_after=3", "hess.stable_after=4", "hess.freeze_distance=0",
                      fmt::format("run.learner_threads={}", learner_threads)},
                     seed);
}

TEST(HessTrainer, TakesTheScriptsSettingsAndResumesExactly) {
  const hrl::TrainConfig c = small_hess(1);
  EXPECT_EQ(test::small("point-maze", 1000, {"phi.method=hess"}).high.c, 50);  // the method's default
  EXPECT_EQ(c.high.c, 10);                                                     // under --set
  EXPECT_EQ(c.env.goal_mode, "eval");  // HESS's single goal
  EXPECT_FALSE(c.low.fresh_phi);
  hrl::Trainer a(c);
  for (int i = 0; i < 5; ++i) a.train_episode();
  io::Archive saved;
  a.save(saved);
  EXPECT_TRUE(saved.has("hess.visits.keys"));
  EXPECT_TRUE(saved.has("phi.priorities"));
  hrl::Trainer b(small_hess(1));
  b.load(saved);
  io::Archive again;
  b.save(again);
  ASSERT_EQ(saved.keys(), again.keys());
  for (const auto& k : saved.keys()) EXPECT_EQ(saved.raw(k), again.raw(k)) << k;
  // An export leaves the priorities out (training state, like the replay's rows), and loads.
  io::Archive exported;
  a.save(exported, /*for_export=*/true);
  EXPECT_GT(saved.raw("phi.priorities").size(), 100'000u);
  EXPECT_TRUE(exported.raw("phi.priorities").empty());
  hrl::Trainer from_export(small_hess(1));
  from_export.load(exported);
  EXPECT_EQ(from_export.env_steps(), a.env_steps());
  EXPECT_TRUE(std::isfinite(from_export.evaluate_success(from_export.test_env(), 1).final_distance));
  // Both go on identically through rounds, rebuilds and count-based decisions.
  test::expect_same_run(a, b, 5, "hess resumed");
}

TEST(HessTrainer, LearnerThreadsDoNotChangeTheRun) {
  hrl::Trainer one(small_hess(1)), two(small_hess(2));
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: nothing to compare";
  ASSERT_TRUE(two.has_worker());
  EXPECT_GT(test::expect_same_run(one, two, 9, "hess threads").get("phi_updates"), 0);
}

TEST(HessTrainer, AKilledAndResumedRunWritesTheSameFiles) {
  test::expect_resume_continues_exactly(small_hess(1, 1300), small_hess(1, 1300, 2), "hess", 7);
}

// progress.csv keeps the columns that runs had before the log became records (old runs plot
// beside new ones), and a method's own columns (HESS's) come after them, before the wall
// clock. The HESS run fills its own: count_prob and the share of count-based decisions.
TEST(RunLog, ProgressColumnsAreTheSharedOnesThenTheMethodsOwn) {
  const std::vector<std::string> before{
      "episode",          "env_steps",       "phi_loss",       "phi_slowness",     "phi_push",
      "phi_hinge_active", "phi_updates",     "low_actor_loss", "low_critic_loss",  "low_q",
      "low_updates",      "high_critic_loss", "high_policy_loss", "high_q",        "high_updates",
      "train_success",    "final_distance",  "high_reward",    "subgoal_distance", "coverage",
      "subgoal_reach",    "subgoal_progress", "delta_norm",    "phi_norm",         "phi_step",
      "intrinsic_reward", "wall_time_s",     "wall_steps_per_s"};
  EXPECT_EQ(exp::progress_columns(hrl::Trainer(test::small("point-maze", 1000, {}))), before);
  std::vector<std::string> hess = before;
  hess.insert(hess.end() - 2, {"phi_stable", "count_prob", "count_subgoals", "phi_frozen"});
  const auto dir = test::fresh_dir("hess_log");
  test::run(small_hess(1, 1300), dir);
  const io::CsvTable p(exp::RunFiles{dir}.progress());
  ASSERT_EQ(p.header(), hess);
  ASSERT_EQ(p.rows(), 13u);
  const size_t prob = p.column("count_prob"), share = p.column("count_subgoals"), stable = p.column("phi_stable");
  int count_based = 0, rounds = 0;
  for (size_t r = 0; r < p.rows(); ++r) {
    EXPECT_GT(p.number(r, prob), 0.0) << r;  // sigmoid(1 - 20 S) > 0
    EXPECT_LE(p.number(r, prob), 1.0) << r;
    const double s = p.number(r, share);
    EXPECT_TRUE(s >= 0 && s <= 1) << r << " " << s;
    count_based += s > 0;
    rounds += std::isfinite(p.number(r, stable));
  }
  EXPECT_EQ(p.number(0, share), 0.0);  // no count-based subgoal before hess.start_explore
  EXPECT_GT(count_based, 0);
  EXPECT_EQ(rounds, 6);  // after episodes 2, 4, ..., 12 (hess.round_every = 2)
  std::filesystem::remove_all(dir);
}

// A HESS run logged before the method had its own columns (the binary of 1c44e79) resumes: its
// progress.csv gains them once, NaN in the rows it had, and the new rows fill them.
TEST(RunLog, AnOlderHessLogGainsTheMethodsColumnsAtTheResume) {
  const auto dir = test::fresh_dir("hess_old_log");
  EXPECT_FALSE(test::run(small_hess(1, 1300), dir, /*stop_after=*/6).finished);
  const std::filesystem::path progress = exp::RunFiles{dir}.progress();
  {  // the file as the older binary wrote it: without the four columns
    const io::CsvTable t(progress);
    std::string text;
    std::vector<size_t> keep;
    for (size_t c = 0; c < t.header().size(); ++c)
      if (!(t.header()[c] == "phi_stable" || t.header()[c].starts_with("count_") || t.header()[c] == "phi_frozen"))
        keep.push_back(c);
    for (long r = -1; r < static_cast<long>(t.rows()); ++r) {
      for (size_t i = 0; i < keep.size(); ++i)
        text += (i ? "," : "") + (r < 0 ? t.header()[keep[i]] : t.text(static_cast<size_t>(r), keep[i]));
      text += "\n";
    }
    io::write_file_atomic(progress, text);
    ASSERT_EQ(io::CsvTable(progress).header().size(), t.header().size() - 4);
  }
  exp::TrainOptions o;
  o.out = dir;
  o.resume = true;
  o.progress = false;
  EXPECT_TRUE(exp::train_run(hrl::TrainConfig{}, o).finished);
  const io::CsvTable after(progress);
  ASSERT_EQ(after.rows(), 13u);
  const size_t prob = after.column("count_prob");
  // NaN in the rows kept from before (up to the checkpoint the resume went on from), filled after.
  size_t old_rows = 0;
  while (old_rows < after.rows() && std::isnan(after.number(old_rows, prob))) ++old_rows;
  EXPECT_GE(old_rows, 1u);
  EXPECT_LE(old_rows, 6u);
  for (size_t r = old_rows; r < after.rows(); ++r) EXPECT_FALSE(std::isnan(after.number(r, prob))) << r;
  // What is upgraded and what is not: a header that is the columns with some left out (rows
  // that `keep` drops dropped), and neither another header nor an empty file.
  const auto all = [](const std::vector<std::string>&) { return true; };
  const std::vector<std::string> columns{"episode", "env_steps", "count_prob", "wall_time_s"};
  io::write_file_atomic(progress, "episode,env_steps,wall_time_s\n0,100,1.5\n1,200,3\n");
  EXPECT_EQ(exp::with_missing_columns(progress, columns, [](const std::vector<std::string>& row) { return row[0] == "0"; }),
            "episode,env_steps,count_prob,wall_time_s\n0,100,nan,1.5\n");
  io::write_file_atomic(progress, "episode,env_steps,something_else\n");
  EXPECT_FALSE(exp::with_missing_columns(progress, columns, all));
  io::write_file_atomic(progress, "episode,env_steps,count_prob,wall_time_s\n");
  EXPECT_FALSE(exp::with_missing_columns(progress, columns, all));  // already the columns
  std::filesystem::remove_all(dir);
}

TEST(Stability, PhiSnapshotsAtEveryEvaluationAndTheChangeBetweenThem) {
  const auto dir = test::fresh_dir("stability");
  test::run(test::small("point-maze", 1000, {"env.max_episode_steps=100", "phi.start_episode=0",
                                             "eval.phi_snapshots=true"}),
            dir);
  const exp::RunFiles files{dir};
  const auto snapshots = files.phi_snapshots();
  const io::CsvTable eval(files.eval());
  ASSERT_EQ(snapshots.size(), eval.rows());  // one per evaluation, the closing one included
  EXPECT_EQ(snapshots.front().filename(), "phi-step-0000000400.ckpt");
  EXPECT_LT(std::filesystem::file_size(snapshots.front()), 10'000u);  // phi's weights alone
  // The last snapshot again, later: phi did not move between the two.
  std::filesystem::copy_file(snapshots.back(), files.phi_snapshot(99999));
  auto trainer = exp::load_hierarchical_run(dir, "the test");
  const auto rows = exp::phi_stability(*trainer, files.phi_snapshots(), 500, 0);
  ASSERT_EQ(rows.size(), snapshots.size() + 1);
  EXPECT_TRUE(std::isnan(rows[0].change));
  for (size_t i = 1; i + 1 < rows.size(); ++i) {
    EXPECT_GT(rows[i].change, 0) << i;  // phi learns at every step
    EXPECT_NEAR(rows[i].relative, rows[i].change / rows[i].spread, 1e-12);
  }
  EXPECT_EQ(rows.back().env_steps, 99999);
  EXPECT_EQ(rows.back().change, 0.0);
  // A run without snapshots has none to compare.
  std::filesystem::remove_all(dir);
}

TEST(HessConfig, EveryHessKeyIsListedAsAddedInFormatTwo) {
  hrl::TrainConfig config;
  OptionBinder binder;
  exp::bind_config(config, binder);
  size_t hess_keys = 0;
  for (const std::string& key : binder.keys()) {
    if (!key.starts_with("hess.") && key != "eval.phi_snapshots") continue;
    ++hess_keys;
    bool listed = false;
    for (const exp::AddedKey& a : exp::kKeysAdded) listed |= a.key == key && a.format == 2;
    EXPECT_TRUE(listed) << key;
  }
  EXPECT_EQ(hess_keys, exp::kKeysAdded.size());
}

}  // namespace
}  // namespace lesson
