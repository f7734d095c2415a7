// Flat SAC (baselines.md 1) in the harness: what it stores, that it runs and resumes as every
// method does, and that it learns to approach the goal (a sign or gradient error fails).
#include "lesson/baselines/flat_sac.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <thread>

#include "error_of.h"
#include "lesson/baselines/emi.h"
#include "lesson/exp/analysis.h"
#include "lesson/exp/methods.h"
#include "lesson/io/archive.h"
#include "run_util.h"

namespace lesson {
namespace {

using test::fresh_dir;
using test::run;
using test::small;

hrl::TrainConfig flat(long steps, std::vector<std::string> sets = {}, uint64_t seed = 1) {
  sets.insert(sets.begin(), {"phi.method=sac", "flat.batch=32", "flat.random_steps=150"});
  return small("point-maze", steps, sets, seed);
}

TEST(FlatSac, IsMadeForItsMethodName) {
  EXPECT_NE(dynamic_cast<baselines::FlatSac*>(exp::make_agent(flat(1000)).get()), nullptr);
  const auto e = test::error_of([] { small("point-maze", 100, {"phi.method=sacc"}); });
  EXPECT_NE(e.find("phi.method"), std::string::npos) << e;
  EXPECT_NE(e.find("sac"), std::string::npos) << e;  // the valid names are listed
}

// Each stored transition: x = s ⊕ G before and after the step, the env's reward
// -0.1 ||xy' - G|| (Point: obs[0:2] is x, y), mask 1 until success; one update per step once
// the buffer holds more than a batch.
TEST(FlatSac, StoresTheEnvTransitionAndUpdatesOncePerStep) {
  baselines::FlatSac agent(flat(100000, {"env.max_episode_steps=60"}));
  const hrl::EpisodeStats first = agent.train_episode();
  EXPECT_EQ(agent.replay().size(), 60);
  // Step t updates before its own transition is stored: from t = 33, once more than 32 are.
  EXPECT_EQ(first.get("low_updates"), 60 - 33);
  const hrl::EpisodeStats second = agent.train_episode();
  EXPECT_EQ(second.get("low_updates"), 60);
  EXPECT_TRUE(std::isfinite(second.get("low_critic_loss")));
  rl::TransitionReplay::Batch all;
  Rng rng(3);
  agent.replay().sample(agent.replay().size(), rng, all);
  const int obs_dim = static_cast<int>(agent.train_env().spec().observation.dim());
  const int x_dim = obs_dim + 2;
  const double success_distance = agent.train_env().spec().success_distance;
  double reward_sum = 0;
  for (int i = 0; i < agent.replay().size(); ++i) {
    const float* next = all.next_obs.data() + i * x_dim;
    const double d = std::hypot(next[0] - next[obs_dim], next[1] - next[obs_dim + 1]);
    EXPECT_NEAR(all.reward[i], -0.1 * d, 1e-5) << i;
    EXPECT_EQ(all.mask[i], d < success_distance ? 0.f : 1.f) << i;  // done at success only
    reward_sum += all.reward[i];
  }
  EXPECT_NEAR(first.get("high_reward") + second.get("high_reward"), reward_sum, 1e-3);
}

// Quirk E2 is LESSON's agent's (it copies the Point's action after the env scaled it in place):
// the flat methods store the action they took, so their critic learns Q at the actions their
// policy proposes. The method's default sits over the preset and under --set.
TEST(FlatSac, StoresThePointsActionAsTakenUnlessE2IsAskedFor) {
  EXPECT_FALSE(flat(1000).env.maze.robot.point_scale_stored_action);
  for (const char* method : {"emi", "dco"})
    EXPECT_FALSE(small("point-maze", 1000, {std::string("phi.method=") + method}).env.maze.robot.point_scale_stored_action)
        << method;
  exp::PresetRequest r;
  r.preset = "point-maze";
  EXPECT_TRUE(exp::resolve_config(r).env.maze.robot.point_scale_stored_action);  // LESSON keeps the quirk
  r.method = "sac";
  EXPECT_FALSE(exp::resolve_config(r).env.maze.robot.point_scale_stored_action);
  r.sets = {"env.point_scale_stored_action=true"};
  EXPECT_TRUE(exp::resolve_config(r).env.maze.robot.point_scale_stored_action);

  // What is stored: the actions taken, uniform in the box during the random steps (with E2 the
  // first entry would stay within 0.2 of zero).
  for (const bool e2 : {false, true}) {
    baselines::FlatSac agent(
        flat(100000, {"env.max_episode_steps=100", fmt::format("env.point_scale_stored_action={}", e2)}));
    agent.train_episode(/*collect_only=*/true);
    rl::TransitionReplay::Batch all;
    Rng rng(3);
    agent.replay().sample(agent.replay().size(), rng, all);
    const int act_dim = 2;
    float widest = 0;
    for (int i = 0; i < agent.replay().size(); ++i) widest = std::max(widest, std::abs(all.action[i * act_dim]));
    if (e2) {
      EXPECT_LE(widest, 0.2f + 1e-6f);
    } else {
      EXPECT_GT(widest, 0.5f);
    }
  }
}

// flat.unit_actions: the SAC, its replay and its critic work in [-1, 1]^n, and the env gets the
// action times its bound (the Ant's 16). Without it, the Ant's +-16 is what the critic sees.
TEST(FlatSac, ActsInTheUnitBoxAndStepsTheEnvAtItsBound) {
  for (const bool unit : {true, false}) {
    hrl::TrainConfig c = small("ant-maze", 100000,
                               {"phi.method=sac", "flat.batch=32", "flat.random_steps=150", "env.max_episode_steps=60",
                                fmt::format("flat.unit_actions={}", unit)});
    baselines::FlatSac agent(c);
    const double bound = agent.train_env().spec().action_max;
    ASSERT_EQ(bound, 16.0);
    agent.train_episode(/*collect_only=*/true);
    rl::TransitionReplay::Batch all;
    Rng rng(3);
    agent.replay().sample(agent.replay().size(), rng, all);
    float widest = 0;
    for (float a : all.action) widest = std::max(widest, std::abs(a));
    const double box = unit ? 1.0 : bound;
    EXPECT_LE(widest, box) << unit;
    EXPECT_GT(widest, 0.5 * box) << unit;

    // The greedy action at the env is the SAC's own times the bound (unit) or the SAC's own.
    std::vector<float> x(agent.train_env().spec().observation.dim() + 2), env_action(8), own(8);
    agent.greedy_action(agent.train_env().obs(), x, env_action);
    agent.sac().act(x, own, /*deterministic=*/true, rng);
    for (int i = 0; i < 8; ++i) {
      EXPECT_LE(std::abs(own[i]), box) << i;
      EXPECT_FLOAT_EQ(env_action[i], static_cast<float>(own[i] * (unit ? bound : 1.0))) << i;
    }
  }
}

// Killed after 5 episodes: the last checkpoint is the evaluation after episode 3.
TEST(FlatSac, SameSeedSameRunAndAResumeContinuesExactly) {
  test::expect_resume_continues_exactly(flat(60 * 9, {"env.max_episode_steps=60"}),
                                        flat(60 * 9, {"env.max_episode_steps=60"}, 2), "flat");
}

TEST(FlatSac, RefusesWhatNeedsASubgoalSpaceAndVizDrawsTheMazeAlone) {
  const auto d = fresh_dir("flat_viz");
  run(flat(60 * 4, {"env.max_episode_steps=60"}), d);
  auto e = test::error_of([&] { exp::load_hierarchical_run(d, "slowness"); });
  EXPECT_NE(e.find("slowness needs a hierarchical run"), std::string::npos) << e;
  EXPECT_NE(e.find("'sac'"), std::string::npos) << e;
  e = test::error_of([&] {
    baselines::FlatSac agent(flat(1000));
    agent.load_transfer(io::Archive::load(exp::RunFiles{d}.latest()));
  });
  EXPECT_NE(e.find("no learned part to transfer"), std::string::npos) << e;
  // viz draws its rollout in the maze alone: one panel, half the two-panel width, and says why.
  exp::VizOptions o;
  o.out = d / "viz.png";
  const auto drawn = exp::draw_rollout(d, o);
  EXPECT_NE(drawn.note.find("sac has no representation"), std::string::npos) << drawn.note;
  EXPECT_EQ(test::png_size(o.out), std::make_pair(o.width / 2, o.height));
  std::filesystem::remove_all(d);
}

// With a second learner thread (Q2's share of each update there) flat SAC and EMI on it run
// bit for bit as on one: every progress.csv column of every episode, then every checkpoint entry.
TEST(FlatSac, LearnerThreadsDoNotChangeTheRun) {
  if (std::thread::hardware_concurrency() < 2) GTEST_SKIP() << "one core: nothing to compare";
  for (const char* method : {"sac", "emi"}) {
    auto config = [&](int threads) {
      return flat(100000, {fmt::format("phi.method={}", method), "env.max_episode_steps=60", "emi.batch=64",
                           fmt::format("run.learner_threads={}", threads)});
    };
    baselines::FlatSac one(config(1), std::string(method) == "emi" ? &baselines::make_emi : nullptr),
        two(config(2), std::string(method) == "emi" ? &baselines::make_emi : nullptr);
    ASSERT_TRUE(two.has_worker()) << method;
    EXPECT_FALSE(one.has_worker()) << method;
    EXPECT_GT(test::expect_same_run(one, two, 5, method).get("low_updates"), 0) << method;
  }
}

// The learning check: on Point Maze with 100-step episodes and goals anywhere in the maze,
// 15k env steps of flat SAC bring its greedy rollouts much closer to their goals than the same
// agent untrained (a flipped reward sign, a wrong mask or a broken gradient does not).
TEST(FlatSac, LearnsToApproachItsGoals) {
  // Seeds 1-4 pass with margin (success 0.02-0.20 -> 0.30-0.54, distance x0.51-0.60); seed 5
  // collapsed again by 15k steps (x0.82): flat SAC on this dense, deceptive reward is not monotone.
  const auto config = flat(15000, {"env.max_episode_steps=100", "flat.hidden=64,64", "flat.batch=64",
                                   "flat.random_steps=1000", "run.learner_threads=1"});
  baselines::FlatSac untrained(config), trained(config);
  while (!trained.finished()) trained.train_episode();
  const auto before = untrained.evaluate_success(untrained.train_env(), 50);
  const auto after = trained.evaluate_success(trained.train_env(), 50);
  std::printf("success %.2f -> %.2f, final distance %.2f -> %.2f\n", before.success, after.success,
              before.final_distance, after.final_distance);
  EXPECT_LT(after.final_distance, 0.75 * before.final_distance);
  EXPECT_GE(after.success, before.success + 0.15);
}

}  // namespace
}  // namespace lesson
