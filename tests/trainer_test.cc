// The training loop end to end on short runs: config errors, reproducibility, checkpoints,
// resume, early stopping, freezing and transfer.
#include "lesson/hrl/trainer.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "error_of.h"
#include "run_util.h"

#include <filesystem>
#include <fstream>
#include <thread>

#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/event_writer.h"
#include "lesson/exp/methods.h"
#include "lesson/exp/run.h"
#include "lesson/rl/replay.h"

namespace lesson {
namespace {

namespace fs = std::filesystem;

using test::comparable;
using test::fresh_dir;
using test::run;
using test::small;
using test::error_of;

TEST(TrainConfig, ErrorsNameTheKey) {
  auto e = error_of([] { small("nchain", 100, {"high.cc=3"}); });
  EXPECT_NE(e.find("unknown option 'high.cc'"), std::string::npos) << e;
  EXPECT_NE(e.find("high.c,"), std::string::npos) << e;  // the nearest keys, not all ~200
  EXPECT_LT(e.size(), 300u) << e;
  e = error_of([] { small("nchain", 100, {"low.lr_critc=1e-3"}); });
  EXPECT_NE(e.find(": low.lr_critic,"), std::string::npos) << e;  // one edit away: first
  e = error_of([] { small("nchain", 100, {"high.c=three"}); });
  EXPECT_NE(e.find("'high.c'"), std::string::npos) << e;
  e = error_of([] { small("nchain", 100, {"low.random_eps=1.5"}); });
  EXPECT_NE(e.find("low.random_eps"), std::string::npos) << e;
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
  e = error_of([] { small("no-such-task", 100); });
  EXPECT_NE(e.find("unknown preset 'no-such-task'"), std::string::npos) << e;
  EXPECT_NE(e.find("ant-maze"), std::string::npos) << e;
  // A bad key inside a preset file names the file and the key.
  const fs::path bad = fs::temp_directory_path() / "lesson_bad_preset.toml";
  std::ofstream(bad) << "[run]\nenv = \"nchain\"\n[phi]\nmargn = 1.0\n";
  exp::PresetRequest r;
  r.preset = bad.string();
  e = error_of([&] { exp::resolve_config(r); });
  EXPECT_NE(e.find("lesson_bad_preset.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("phi.margn"), std::string::npos) << e;
  // c must fit in an episode.
  e = error_of([] { hrl::Trainer t(small("nchain", 100, {"high.c=80"})); });
  EXPECT_NE(e.find("high.c"), std::string::npos) << e;
}

// The presets are built in: the same text as the source tree's configs/ (a stale build would
// differ), independent of it at run time; LESSON_CONFIGS=DIR reads DIR instead.
TEST(TrainConfig, PresetsAreBuiltInUnlessLessonConfigsNamesAFolder) {
  ASSERT_EQ(std::getenv("LESSON_CONFIGS"), nullptr);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(LESSON_SOURCE_CONFIGS)) {
    if (e.path().extension() != ".toml") continue;
    files.push_back(e.path().stem().string());
    std::ifstream in(e.path(), std::ios::binary);
    const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    EXPECT_EQ(exp::preset_source(files.back()).text, text) << e.path();
  }
  std::sort(files.begin(), files.end());
  EXPECT_EQ(exp::preset_names(), files);
  EXPECT_NE(exp::preset_source("nchain").origin.find("built in"), std::string::npos);

  const fs::path dir = fresh_dir("configs_override");
  fs::create_directories(dir);
  std::ofstream(dir / "mine.toml") << "[run]\nenv = \"nchain\"\n[high]\nc = 7\n";
  std::ofstream(dir / "broken.toml") << "[high]\ncc = 7\n";
  ::setenv("LESSON_CONFIGS", dir.c_str(), 1);
  EXPECT_EQ(exp::preset_names(), (std::vector<std::string>{"broken", "mine"}));
  exp::PresetRequest r;
  r.preset = "mine";
  EXPECT_EQ(exp::resolve_config(r).high.c, 7);
  r.preset = "broken";
  auto e = error_of([&] { exp::resolve_config(r); });
  EXPECT_NE(e.find((dir / "broken.toml").string() + ": unknown option 'high.cc'"), std::string::npos) << e;
  r.preset = "nchain";
  e = error_of([&] { exp::resolve_config(r); });
  EXPECT_NE(e.find("unknown preset 'nchain' (looked in " + dir.string() + "); valid: broken, mine"),
            std::string::npos) << e;
  ::unsetenv("LESSON_CONFIGS");
  fs::remove_all(dir);
  EXPECT_EQ(exp::preset_names(), files);
}

TEST(TrainConfig, EveryPresetResolvesInBothVariants) {
  for (const auto& name : exp::preset_names())
    for (const char* variant : {"reference", "paper"}) {
      exp::PresetRequest r;
      r.preset = name;
      r.variant = variant;
      const hrl::TrainConfig c = exp::resolve_config(r);
      EXPECT_EQ(c.low.algo, std::string(variant) == "paper" ? "sac" : "ddpg") << name;
    }
  exp::PresetRequest push;
  push.preset = "ant-push";
  const auto c = exp::resolve_config(push);
  EXPECT_EQ(c.high.c, 50);
  EXPECT_EQ(c.high.abs_range, 20.0);
  exp::PresetRequest point;
  point.preset = "point-maze";
  EXPECT_EQ(exp::resolve_config(point).high.c, 10);
}

// The reference's low-level schedule: each rate halves at every multiple of lr_decay_every,
// from its own base (algorithm.md 2.4 step 1; the critic's was once replaced by the actor's).
TEST(LowLevel, LearningRatesHalveEveryNEpisodesFromTheirOwnBase) {
  EXPECT_EQ(hrl::decayed_lr(2e-4, 0, 3000), 2e-4);
  EXPECT_EQ(hrl::decayed_lr(2e-4, 2999, 3000), 2e-4);
  EXPECT_EQ(hrl::decayed_lr(2e-4, 3000, 3000), 1e-4);
  EXPECT_EQ(hrl::decayed_lr(2e-4, 8999, 3000), 5e-5);
  EXPECT_EQ(hrl::decayed_lr(2e-4, 9000, 3000), 2.5e-5);
  EXPECT_EQ(hrl::decayed_lr(2e-4, 9000, 0), 2e-4);
  hrl::LowSection low;
  low.ddpg.actor_hidden = low.ddpg.critic_hidden = {8};
  low.ddpg.lr_actor = 2e-4;
  low.ddpg.lr_critic = 3e-4;
  low.lr_decay_every = 10;
  Rng rng(1);
  hrl::DdpgLowLevel l(4, 2, 2, 1.0, low, rng);
  for (long e = 0; e < 10; ++e) l.start_episode(e);
  EXPECT_EQ(l.ddpg().actor_optimizer().lr(), 2e-4);
  EXPECT_EQ(l.ddpg().critic_optimizer().lr(), 3e-4);
  for (long e = 10; e < 20; ++e) l.start_episode(e);
  EXPECT_EQ(l.ddpg().actor_optimizer().lr(), 1e-4);
  EXPECT_EQ(l.ddpg().critic_optimizer().lr(), 1.5e-4);
  l.start_episode(20);
  EXPECT_EQ(l.ddpg().actor_optimizer().lr(), 5e-5);
  EXPECT_EQ(l.ddpg().critic_optimizer().lr(), 7.5e-5);
}

// The low level's reward and terminal rule (algorithm.md 2.6), by hand and from a stored episode.
TEST(LowLevel, RewardIsMinusCoeffTimesTheDistanceFromTheNextAgToTheSubgoal) {
  const std::vector<float> g{1.f, 2.f};
  const auto r = hrl::low_reward(std::vector<float>{4.f, 6.f}, g, 0.1, 0.1);  // d = 5
  EXPECT_FLOAT_EQ(r.reward, -0.5f);
  EXPECT_EQ(r.not_done, 1.f);
  EXPECT_EQ(hrl::low_reward(std::vector<float>{1.f, 2.1f}, g, 0.1, 0.1).not_done, 0.f);  // d = 0.1
  EXPECT_EQ(hrl::low_reward(std::vector<float>{1.f, 2.11f}, g, 0.1, 0.1).not_done, 1.f);
  EXPECT_FLOAT_EQ(hrl::low_reward(std::vector<float>{1.f, 2.f}, g, 0.01, 0.1).reward, 0.f);

  // An episode whose stored values make the reward a known function of t: obs_t = (t, 0),
  // ag_t = (t, 0), g_t = (t + 1 + 0.01 t, 0). So ||ag_{t+1} - g_t|| = 0.01 t (with ag_t instead
  // of ag_{t+1} it would be 1 + 0.01 t), r_t = -0.1 * 0.01 t, terminal for t <= 10.
  const int T = 40;
  rl::EpisodeLayout layout{T, 2, 2, 1, 0};
  rl::EpisodeReplay replay(2, layout);
  rl::Episode ep;
  ep.resize(layout);
  for (int t = 0; t <= T; ++t) {
    ep.obs[2 * t] = static_cast<float>(t);
    ep.ag[2 * t] = static_cast<float>(t);
    if (t < T) ep.goal[2 * t] = static_cast<float>(t + 1 + 0.01 * t);
  }
  replay.store(ep);
  hrl::LowSection low;
  low.ddpg.actor_hidden = low.ddpg.critic_hidden = {8};
  low.batch = 256;
  Rng init(1), rng(2);
  hrl::DdpgLowLevel l(2, 2, 1, 1.0, low, init);
  l.build_batch(replay, rng);
  int terminal = 0;
  for (int i = 0; i < low.batch; ++i) {
    const int t = static_cast<int>(l.batch().obs[2 * i]);
    EXPECT_EQ(l.batch().next_obs[2 * i], t + 1.f);
    EXPECT_NEAR(l.batch_reward()[i], -0.1 * 0.01 * t, 1e-6) << "t = " << t;
    // 0.01 t against 0.1 in float: t = 10 sits on the threshold, so it is left out.
    if (t != 10) {
      EXPECT_EQ(l.batch_not_done()[i], 0.01 * t > 0.1 ? 1.f : 0.f) << "t = " << t;
    }
    terminal += l.batch_not_done()[i] == 0.f;
  }
  EXPECT_GT(terminal, 0);
}

// low.fresh_phi (algorithm.md's option for Quirk A1): the subgoal and the achieved goal are
// recomputed with phi as it is at sample time, keeping each interval's delta. The episode was
// stored with phi = identity (ag_t = s_t = (t, 0)) and subgoals g_t = ag_t0 + (3, 0) for
// c = 10, t0 = 10 floor(t / 10); phi is now 2 s. So g' = (2 t0 + 3, 0), ag' = (2 t + 2, 0) and
// r = -0.1 |2 (t - t0) - 1|, never terminal; the stored values would give r = -0.1 |t - t0 - 2|.
TEST(LowLevel, FreshPhiRecomputesTheSubgoalAndTheRewardWithTheCurrentPhi) {
  struct Doubled final : subgoal::Space {
    std::string name() const override { return "doubled"; }
    int dim() const override { return 2; }
    void encode(const float* obs, int n, float* out) const override {
      for (int i = 0; i < 2 * n; ++i) out[i] = 2 * obs[i];
    }
  } doubled;
  const int T = 40, c = 10;
  rl::EpisodeLayout layout{T, 2, 2, 1, 0};
  rl::EpisodeReplay replay(2, layout);
  rl::Episode ep;
  ep.resize(layout);
  for (int t = 0; t <= T; ++t) {
    ep.obs[2 * t] = ep.ag[2 * t] = static_cast<float>(t);
    if (t < T) ep.goal[2 * t] = static_cast<float>(t / c * c + 3);
  }
  replay.store(ep);
  hrl::LowSection low;
  low.ddpg.actor_hidden = low.ddpg.critic_hidden = {8};
  low.batch = 256;
  for (const double clip : {200.0, 10.0}) {
    Rng init(1), rng(2), stale_rng(2);
    hrl::DdpgLowLevel stale(2, 2, 1, 1.0, low, init), fresh(2, 2, 1, 1.0, low, init);
    fresh.use_fresh_phi(&doubled, c, clip);
    stale.build_batch(replay, stale_rng);
    fresh.build_batch(replay, rng);
    for (int i = 0; i < low.batch; ++i) {
      const int t = static_cast<int>(fresh.batch().obs[2 * i]);
      const int t0 = t / c * c;
      ASSERT_EQ(stale.batch().obs[2 * i], t) << "the same draws with and without fresh_phi";
      EXPECT_NEAR(stale.batch_reward()[i], -0.1 * std::abs(t - t0 - 2), 1e-6) << "t = " << t;
      const double g = std::min(2.0 * t0 + 3, clip);
      EXPECT_EQ(fresh.batch().goal[2 * i], g) << "t = " << t;
      EXPECT_EQ(fresh.batch().next_ag[2 * i], 2 * t + 2) << "t = " << t;
      EXPECT_NEAR(fresh.batch_reward()[i], -0.1 * std::abs(2 * t + 2 - g), 1e-5) << "t = " << t;
      EXPECT_EQ(fresh.batch_not_done()[i], 1.f);
    }
  }
}

// low.sac_unit_actions: the SAC works in [-1, 1]^n and the env gets the bound times that. With
// bound 16 it is the bound-1 SAC bit for bit on the stored actions divided by 16, and its
// actions are that SAC's times 16.
TEST(LowLevel, SacActsInTheUnitBoxScaledToTheBound) {
  const int T = 20;
  rl::EpisodeLayout layout{T, 2, 2, 2, 0};
  rl::EpisodeReplay at_bound(2, layout), in_unit(2, layout);
  rl::Episode ep;
  ep.resize(layout);
  Rng fill(5);
  for (int t = 0; t <= T; ++t) {
    ep.obs[2 * t] = ep.ag[2 * t] = static_cast<float>(t);
    ep.obs[2 * t + 1] = ep.ag[2 * t + 1] = static_cast<float>(-t);
    if (t < T) {
      ep.goal[2 * t] = ep.goal[2 * t + 1] = 3;
      for (int j = 0; j < 2; ++j) ep.action[2 * t + j] = static_cast<float>(fill.uniform(-16, 16));
    }
  }
  at_bound.store(ep);
  for (float& a : ep.action) a /= 16;
  in_unit.store(ep);
  hrl::LowSection low;
  low.algo = "sac";
  low.sac.hidden = {8};
  low.batch = 16;
  hrl::LowSection plain = low;
  plain.sac_unit_actions = false;
  Rng init_a(1), init_b(1);
  hrl::SacLowLevel scaled(2, 2, 2, 16.0, low, init_a), unit(2, 2, 2, 1.0, plain, init_b);
  for (int k = 0; k < 3; ++k) {
    Rng ra(2), rb(2), sa(3 + k), sb(3 + k);
    const rl::LowLosses la = scaled.update(at_bound, k, ra, sa), lb = unit.update(in_unit, k, rb, sb);
    EXPECT_FLOAT_EQ(la.critic, lb.critic) << k;
    EXPECT_FLOAT_EQ(la.actor, lb.actor) << k;
  }
  const std::vector<float> obs{4, -4}, goal{3, 3};
  std::vector<float> a(2), b(2);
  Rng act_a(7), act_b(7);
  scaled.act(obs, goal, /*explore=*/true, act_a, a);
  unit.act(obs, goal, /*explore=*/true, act_b, b);
  for (int j = 0; j < 2; ++j) {
    EXPECT_LE(std::abs(b[j]), 1.f);
    EXPECT_FLOAT_EQ(a[j], 16 * b[j]) << j;
  }
  // Without the key the bound reaches the SAC: its actions span +-16 and its critic sees them.
  hrl::LowSection wide = plain;
  Rng init_c(1);
  hrl::SacLowLevel raw(2, 2, 2, 16.0, wide, init_c);
  EXPECT_EQ(raw.sac().config().hidden, low.sac.hidden);
  Rng ra(2), sa(3);
  EXPECT_NE(raw.update(at_bound, 0, ra, sa).critic, scaled.update(at_bound, 0, ra, sa).critic);
}

// The diagnostics columns on NChain with the lowest-bit feature, where they are known: phi is
// the state's lowest bit (0 or 1), so phi_norm and phi_step (the fraction of the 74 steps on odd
// states, and that flip the bit) are multiples of 1/74 in [0, 1], and the high level's
// uniform deltas in [-abs_range, abs_range] have mean norm abs_range / 2 in 1-D.
TEST(Trainer, DiagnosticsColumnsOnAKnownFeature) {
  const auto d = fresh_dir("diagnostics");
  run(small("nchain", 74 * 40, {"phi.method=lowest-bit", "high.abs_range=1"}), d);
  const auto rows = io::read_csv(d / "progress.csv");
  auto col = [&](const std::string& name) {
    const auto it = std::find(rows[0].begin(), rows[0].end(), name);
    EXPECT_NE(it, rows[0].end()) << name;
    return static_cast<size_t>(it - rows[0].begin());
  };
  double delta = 0;
  for (size_t r = 1; r < rows.size(); ++r) {
    const double reach = std::stod(rows[r][col("subgoal_reach")]);
    EXPECT_GE(reach, 0.0);
    EXPECT_LE(reach, 1.0);
    EXPECT_LE(std::stod(rows[r][col("subgoal_progress")]), 1.0);
    const double norm = std::stod(rows[r][col("phi_norm")]), step = std::stod(rows[r][col("phi_step")]);
    for (double v : {norm, step}) {
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
      EXPECT_NEAR(v * 74, std::round(v * 74), 1e-6);
    }
    EXPECT_GT(step, 0.0);
    delta += std::stod(rows[r][col("delta_norm")]);
  }
  EXPECT_NEAR(delta / (rows.size() - 1), 0.5, 0.06);  // 120 uniform draws
  const auto eval = io::read_csv(d / "eval.csv");
  EXPECT_EQ(eval[0][4], "hard_final_distance");
  EXPECT_EQ(eval[1][4], "nan");  // NChain's goal is not a position
  fs::remove_all(d);
}

// A run evaluates at its end as well as on the interval, so eval.csv's last row is the final
// result: 8 episodes (indices 0-7) with eval.interval = 3 evaluate after episodes 3, 6 and 7.
TEST(Trainer, EvaluatesAtTheEndOfEveryRun) {
  const auto d = fresh_dir("final_eval");
  const auto r = run(small("nchain", 74 * 8), d);
  EXPECT_TRUE(r.finished);
  const auto eval = io::read_csv(d / "eval.csv");
  ASSERT_EQ(eval.size(), 4u);  // header + 3
  EXPECT_EQ(eval[1][0], "3");
  EXPECT_EQ(eval[2][0], "6");
  EXPECT_EQ(eval[3][0], "7");
  EXPECT_EQ(std::stol(eval.back()[1]), 74 * 8);
  fs::remove_all(d);
}

TEST(Trainer, SameSeedSameLogsDifferentSeedDiffers) {
  for (const char* preset : {"nchain", "point-maze"}) {
    const long steps = std::string(preset) == "nchain" ? 740 : 4000;
    std::vector<std::string> sets;
    if (std::string(preset) == "point-maze")
      sets = {"env.max_episode_steps=400", "high.random_episodes=4", "phi.start_episode=1"};
    const auto a = fresh_dir("seed_a"), b = fresh_dir("seed_b"), c = fresh_dir("seed_c");
    run(small(preset, steps, sets, 7), a);
    run(small(preset, steps, sets, 7), b);
    run(small(preset, steps, sets, 8), c);
    EXPECT_EQ(comparable(a / "progress.csv"), comparable(b / "progress.csv")) << preset;
    EXPECT_EQ(comparable(a / "eval.csv"), comparable(b / "eval.csv")) << preset;
    EXPECT_NE(comparable(a / "progress.csv"), comparable(c / "progress.csv")) << preset;
    EXPECT_GT(comparable(a / "eval.csv").size(), 1u) << preset;
    for (const auto& d : {a, b, c}) fs::remove_all(d);
  }
}

TEST(Trainer, CheckpointRoundTripIsExact) {
  hrl::Trainer a(small("point-maze", 100000, {"env.max_episode_steps=100", "phi.start_episode=0"}));
  for (int i = 0; i < 4; ++i) a.train_episode();
  io::Archive saved;
  a.save(saved);
  hrl::Trainer b(small("point-maze", 100000, {"env.max_episode_steps=100", "phi.start_episode=0"}, 99));
  b.load(saved);
  io::Archive again;
  b.save(again);
  ASSERT_EQ(saved.keys(), again.keys());
  for (const auto& k : saved.keys()) EXPECT_EQ(saved.raw(k), again.raw(k)) << k;
  // And both continue identically.
  const auto sa = a.train_episode(), sb = b.train_episode();
  EXPECT_EQ(sa.get("phi_loss"), sb.get("phi_loss"));
  EXPECT_EQ(sa.get("low_critic_loss"), sb.get("low_critic_loss"));
  EXPECT_EQ(sa.get("final_distance"), sb.get("final_distance"));
}

TEST(Trainer, CraftedCountersAreRefusedNamingTheEntry) {
  // A checkpoint is input: counts read from it size buffers and place the next write. Each
  // crafted value below is refused, naming the entry, where it would otherwise load and write
  // past a buffer later (or allocate without bound).
  const auto config = small("point-maze", 100000, {"env.max_episode_steps=100"});
  io::Archive saved;
  {
    hrl::Trainer a(config);
    for (int i = 0; i < 3; ++i) a.train_episode();
    a.save(saved);
  }
  const auto crafted = [&](const std::string& key, std::vector<int64_t> values) {
    io::Archive ar = saved;
    ar.put_i64s(key, values.data(), values.size());
    hrl::Trainer b(config);
    return error_of([&] { b.load(ar); });
  };
  const auto expect_refused = [](const std::string& e, const std::string& key) {
    EXPECT_NE(e.find("entry '" + key + "'"), std::string::npos) << e;
  };
  // Three episodes stored: the next goes to slot 3, not 900 (past what is allocated).
  expect_refused(crafted("low_replay.counters", {3, 900}), "low_replay.counters");
  expect_refused(crafted("low_replay.counters", {int64_t{1} << 40, 0}), "low_replay.counters");
  expect_refused(crafted("low_replay.counters", {-1, 0}), "low_replay.counters");
  expect_refused(crafted("high_replay.counters", {30, 7}), "high_replay.counters");
  expect_refused(crafted("trainer.counters", {-3, 300, 0, 0}), "trainer.counters");
  EXPECT_EQ(crafted("trainer.counters", {3, 300, 0, 0}), "");  // the saved values load
}

TEST(Trainer, ResumedRunEqualsUninterruptedRun) {
  const auto config = small("nchain", 74 * 11, {"phi.start_episode=1", "run.learner_threads=2"});
  const auto whole = fresh_dir("whole"), parts = fresh_dir("parts");
  run(config, whole);
  // Killed after 8 episodes: the last checkpoint is from the evaluation after episode 6, so
  // episode 7's row is redone on resume.
  const auto partial = run(config, parts, 8);
  EXPECT_FALSE(partial.finished);
  exp::TrainOptions o;
  o.out = parts;
  o.resume = true;
  o.progress = false;
  // A resume takes --set for the keys that do not change what is computed, and refuses the rest
  // naming the key, before it touches the run.
  o.resume_sets = {"phi.margin=2"};
  const std::string refused = error_of([&] { exp::train_run(hrl::TrainConfig{}, o); });
  EXPECT_NE(refused.find("'phi.margin'"), std::string::npos) << refused;
  EXPECT_NE(refused.find("run.learner_threads"), std::string::npos) << refused;
  // The rest of the run on one learner thread instead of two: the same bits.
  o.resume_sets = {"run.learner_threads=1"};
  const auto resumed = exp::train_run(hrl::TrainConfig{}, o);
  EXPECT_NE(io::read_file(parts / "config.toml").find("learner_threads = 2"), std::string::npos);
  EXPECT_TRUE(resumed.finished);
  EXPECT_EQ(comparable(whole / "progress.csv"), comparable(parts / "progress.csv"));
  EXPECT_EQ(comparable(whole / "eval.csv"), comparable(parts / "eval.csv"));
  // The wall clock goes on across the resume: wall_time_s is the run's time, not the process's.
  for (const char* csv : {"progress.csv", "eval.csv"}) {
    const io::CsvTable t(parts / csv);
    const size_t w = t.column("wall_time_s");
    for (size_t r = 1; r < t.rows(); ++r) EXPECT_GE(t.number(r, w), t.number(r - 1, w)) << csv << " row " << r;
  }
  {
    const io::CsvTable t(parts / "progress.csv");
    EXPECT_GE(resumed.wall_seconds, t.number(t.rows() - 1, t.column("wall_time_s")));
  }
  // The coverage column (cumulative NChain visits) survived the checkpoint too.
  fs::remove_all(whole);
  fs::remove_all(parts);
}

TEST(Trainer, TensorBoardEventsMirrorTheCsvLogs) {
  const auto d = fresh_dir("tb");
  run(small("nchain", 74 * 7), d);
  fs::path events;
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().filename().string().starts_with("events.out.tfevents.")) events = e.path();
  ASSERT_FALSE(events.empty());
  const auto scalars = io::read_scalar_events(events);
  const auto progress = io::read_csv(d / "progress.csv");
  const auto eval = io::read_csv(d / "eval.csv");
  std::vector<std::pair<int64_t, float>> coverage, hard;
  for (const auto& s : scalars) {
    if (s.tag == "train/coverage") coverage.emplace_back(s.step, s.value);
    if (s.tag == "eval/hard_success") hard.emplace_back(s.step, s.value);
  }
  ASSERT_EQ(coverage.size(), progress.size() - 1);
  ASSERT_EQ(hard.size(), eval.size() - 1);
  for (size_t r = 1; r < progress.size(); ++r) {
    EXPECT_EQ(coverage[r - 1].first, std::stol(progress[r][1]));  // against env steps
    EXPECT_FLOAT_EQ(coverage[r - 1].second, std::stof(progress[r][19]));
  }
  fs::remove_all(d);
}

TEST(Trainer, RefusesToOverwriteARun) {
  const auto d = fresh_dir("twice");
  run(small("nchain", 74), d);
  const auto e = error_of([&] { run(small("nchain", 74), d); });
  EXPECT_NE(e.find("already holds a run"), std::string::npos) << e;
  fs::remove_all(d);
}

// An export (exp::export_run) is the agent saved without its replay buffers, optimizer moments
// and target networks: every other entry of the checkpoint the same, the buffers' counters zero;
// loaded, its targets are its online networks and its moments zero, and it evaluates as the
// run. For every method, since each keeps its own buffers and learners (NOR its
// meta-transitions and TD3s, DCO and flat SAC a transition ring, EMI its own).
TEST(Export, DropsTheBuffersAndNothingElseForEveryMethod) {
  for (const std::string& method : exp::method_names()) {
    const auto config = small("point-maze", 100000, {"phi.method=" + method, "env.max_episode_steps=60",
                                                     "flat.random_steps=50", "nor.initial_episodes=1"});
    auto agent = exp::make_agent(config);
    for (int i = 0; i < 3; ++i) agent->train_episode();
    io::Archive full, light;
    agent->save(full);
    agent->save(light, /*for_export=*/true);
    std::vector<std::string> keys = full.keys();
    keys.push_back(rl::StateIo::kExportKey);
    std::sort(keys.begin(), keys.end());
    ASSERT_EQ(keys, light.keys()) << method;
    int emptied = 0, targets = 0;
    for (const auto& k : full.keys()) {
      if (full.raw(k) == light.raw(k)) continue;
      if (k.ends_with(".counters")) {
        EXPECT_EQ(light.i64s(k), (std::vector<int64_t>{0, 0})) << method << " " << k;
      } else {
        EXPECT_TRUE(light.raw(k).empty()) << method << ": " << k << " changed but was not left out";
        ++emptied;
      }
    }
    EXPECT_GE(emptied, 3) << method << ": no buffer, moment or target was left out";
    // Loaded, it acts as the full checkpoint does (the same networks and env seeds).
    auto a = exp::make_agent(config), b = exp::make_agent(config);
    a->load(full);
    b->load(light);
    io::Archive reloaded;
    b->save(reloaded);
    for (const auto& k : reloaded.keys()) {
      if (k.ends_with("_target")) {
        EXPECT_EQ(reloaded.raw(k), full.raw(k.substr(0, k.size() - 7))) << method << " " << k;
        ++targets;
      }
      if (k.ends_with("adam.m") || k.ends_with("adam.v")) {
        for (float x : reloaded.floats(k)) ASSERT_EQ(x, 0.f) << method << " " << k;
      }
    }
    if (method != "oracle" && method != "lowest-bit" && method != "random-bit") {
      EXPECT_GE(targets, 1) << method;
    }
    const auto ea = a->evaluate_success(a->test_env(), 2), eb = b->evaluate_success(b->test_env(), 2);
    EXPECT_EQ(ea.success, eb.success) << method;
    EXPECT_EQ(ea.final_distance, eb.final_distance) << method;
    EXPECT_EQ(b->env_steps(), agent->env_steps()) << method;
  }
}

TEST(Export, IsARunDirectoryThatEvaluatesAndDoesNotResume) {
  const auto src = fresh_dir("export_src"), out = fresh_dir("export_out");
  run(small("point-maze", 600, {"env.max_episode_steps=200", "phi.start_episode=0"}), src);
  const exp::ExportResult r = exp::export_run(src, out);
  EXPECT_EQ(r.env_steps, 600);
  EXPECT_LT(r.export_bytes, r.run_checkpoint_bytes);
  for (const char* f : {"config.toml", "eval.csv", "progress.csv", "summary.json"})
    EXPECT_EQ(io::read_file(src / f), io::read_file(out / f)) << f;
  EXPECT_FALSE(fs::exists(out.string() + ".tmp-export"));
  auto a = exp::load_run(src), b = exp::load_run(out);
  const auto ea = a->evaluate_success(a->test_env(), 2), eb = b->evaluate_success(b->test_env(), 2);
  EXPECT_EQ(ea.final_distance, eb.final_distance);
  // Training on from empty buffers is not the run continued: refused, naming the way on.
  exp::TrainOptions o;
  o.out = out;
  o.resume = true;
  o.progress = false;
  o.total_steps = 1200;
  const std::string e = error_of([&] { exp::train_run(hrl::TrainConfig{}, o); });
  EXPECT_NE(e.find("is an export"), std::string::npos) << e;
  EXPECT_NE(e.find("--init-from"), std::string::npos) << e;
  EXPECT_EQ(io::read_file(src / "eval.csv"), io::read_file(out / "eval.csv"));  // nothing touched
  // An existing directory is not overwritten; a run without a checkpoint has nothing to export.
  EXPECT_NE(error_of([&] { exp::export_run(src, out); }).find("already exists"), std::string::npos);
  fs::remove_all(out / "checkpoints");
  EXPECT_NE(error_of([&] { exp::export_run(out, fresh_dir("export_none")); }).find("no checkpoint yet"),
            std::string::npos);
  fs::remove_all(src);
  fs::remove_all(out);
}

TEST(Trainer, EarlyStopFreezesPhiAndTheLowLevel) {
  hrl::Trainer t(small("nchain", 100000, {"eval.early_stop=true", "eval.early_stop_episode=2",
                                         "phi.start_episode=0"}));
  for (int i = 0; i < 4; ++i) t.train_episode();  // episodes 0..3: evaluation after 3
  EXPECT_TRUE(t.evaluation_due());
  t.evaluate();
  EXPECT_TRUE(t.low_frozen());
  EXPECT_TRUE(t.phi_frozen());
  const auto s = t.train_episode();
  EXPECT_EQ(s.get("low_updates"), 0);
  EXPECT_EQ(s.get("phi_updates"), 0);
}

TEST(Trainer, PhiFreezesAtTheGivenStep) {
  hrl::Trainer t(small("nchain", 100000, {"phi.freeze_at_step=200", "phi.start_episode=0"}));
  const auto first = t.train_episode();   // steps 0..73: no buffer yet
  const auto second = t.train_episode();  // 74..147
  const auto third = t.train_episode();   // 148..221: stops at 200
  const auto fourth = t.train_episode();
  EXPECT_EQ(first.get("phi_updates"), 0);
  EXPECT_EQ(second.get("phi_updates"), 74);
  EXPECT_EQ(third.get("phi_updates"), 199 - 148);  // after env steps 149..199
  EXPECT_EQ(fourth.get("phi_updates"), 0);
  EXPECT_GT(fourth.get("low_updates"), 0);  // the rest keeps learning
}

TEST(Trainer, UpdateCountsPerEpisode) {
  // Ant-like schedule on the Point: T = 100, c = 10: 10 high transitions per episode; high
  // updates start once the buffer holds more than the batch.
  hrl::Trainer t(small("point-maze", 100000, {"env.max_episode_steps=100", "high.batch=16"}));
  const auto e0 = t.train_episode();
  EXPECT_EQ(e0.get("low_updates"), 20);
  EXPECT_EQ(e0.get("high_updates"), 0);  // 9 transitions pushed during the episode
  const auto e1 = t.train_episode();
  EXPECT_EQ(e1.get("high_updates"), 3);  // decisions at t = 70, 80, 90 see more than 16
  EXPECT_EQ(e1.get("phi_updates"), 0);   // phi starts after episode 10
}

// The second learner thread (critic step beside the actor step, env step beside the per-step
// updates) and the hand-written passes' thread use change nothing: every parameter, optimizer
// state, buffer and stream is the same bit for bit after several episodes, in both variants.
TEST(Trainer, LearnerThreadsDoNotChangeTheRun) {
  for (const char* variant : {"reference", "paper"}) {
    auto config = [&](int threads) {
      exp::PresetRequest r;
      r.preset = "point-maze";
      r.variant = variant;
      r.seed = 4;
      r.steps = 100000;
      r.sets = {"env.max_episode_steps=100", "low.actor_hidden=32,32", "low.critic_hidden=32,32",
                "low.sac_hidden=32,32", "high.hidden=32,32", "phi.hidden=16,16",
                "low.updates_per_episode=20", "phi.start_episode=0", "high.random_episodes=2",
                "high.batch=16", fmt::format("run.learner_threads={}", threads)};
      return exp::resolve_config(r);
    };
    hrl::Trainer one(config(1)), two(config(2));
    if (std::thread::hardware_concurrency() < 2)
      GTEST_SKIP() << "one core: the trainer runs without its second thread, nothing to compare";
    ASSERT_FALSE(one.has_worker());
    ASSERT_TRUE(two.has_worker());
    EXPECT_GT(test::expect_same_run(one, two, 6, variant).get("high_updates"), 0);
  }
}

TEST(Trainer, PaperVariantRuns) {
  exp::PresetRequest r;
  r.preset = "point-maze";
  r.variant = "paper";
  r.seed = 3;
  r.steps = 600;
  r.sets = {"env.max_episode_steps=200", "low.sac_hidden=32,32", "high.hidden=32,32",
            "phi.start_episode=0", "eval.interval=1", "eval.episodes=1"};
  hrl::Trainer t(exp::resolve_config(r));
  t.train_episode();
  const auto s = t.train_episode();
  EXPECT_EQ(s.get("low_updates"), 200);  // one per env step
  EXPECT_EQ(s.get("phi_updates"), 200);
  EXPECT_TRUE(std::isfinite(s.get("low_critic_loss")));
  t.evaluate();
}

TEST(Trainer, TransferLoadsPhiAndTheLowLevel) {
  const auto src = fresh_dir("source");
  run(small("point-maze", 600, {"env.max_episode_steps=200", "phi.start_episode=0"}), src);
  exp::TrainOptions o;
  o.out = fresh_dir("target");
  o.progress = false;
  o.init_from = src;
  auto target_config = small("point-maze", 200, {"env.max_episode_steps=200"}, 5);
  // Compare the loaded weights with the source checkpoint, and the rest with a fresh run.
  hrl::Trainer t(target_config), fresh(target_config);
  const auto ar = io::Archive::load(src / "checkpoints" / "latest.ckpt");
  t.load_transfer(ar);
  io::Archive got, untouched;
  t.save(got);
  fresh.save(untouched);
  // Loaded: phi's weights, the low actor and critic (targets synced to them).
  for (const char* key : {"phi.params", "low.actor", "low.critic"})
    EXPECT_EQ(got.raw(key), ar.raw(key)) << key;
  EXPECT_EQ(got.raw("low.actor_target"), ar.raw("low.actor"));
  EXPECT_EQ(got.raw("low.critic_target"), ar.raw("low.critic"));
  EXPECT_NE(got.raw("phi.params"), untouched.raw("phi.params"));  // the comparison has teeth
  // Fresh: the high level, every optimizer (phi's included), the buffers and the counters.
  for (const auto& key : got.keys()) {
    const bool loaded = key == "phi.params" || key.starts_with("low.actor") ||
                        key.starts_with("low.critic");
    const bool optimizer = key.find("adam") != std::string::npos;
    if (loaded && !optimizer) continue;
    EXPECT_EQ(got.raw(key), untouched.raw(key)) << key << " should start fresh";
  }
  EXPECT_EQ(t.episode(), 0);
  exp::train_run(target_config, o);
  // The run records its source: transfer.json, and init_from in its summary.
  const auto record = nlohmann::json::parse(io::read_file(o.out / "transfer.json"));
  EXPECT_EQ(record["init_from"], fs::absolute(src).lexically_normal().string());
  EXPECT_EQ(record["checkpoint"], fs::absolute(src / "checkpoints" / "latest.ckpt").lexically_normal().string());
  EXPECT_EQ(record["source"]["env"], "point-maze");
  EXPECT_EQ(record["source"]["method"], "lesson");
  EXPECT_EQ(record["source"]["env_steps"], 600);
  EXPECT_EQ(nlohmann::json::parse(io::read_file(o.out / "summary.json"))["init_from"], record["init_from"]);
  const auto exported = fresh_dir("target_export");  // an export keeps the record
  exp::export_run(o.out, exported);
  EXPECT_EQ(io::read_file(exported / "transfer.json"), io::read_file(o.out / "transfer.json"));
  fs::remove_all(exported);
  // A source that does not fit (phi of another size here) is refused, naming --init-from and the
  // source, and leaves no directory behind.
  exp::TrainOptions bad = o;
  bad.out = fresh_dir("target_bad");
  const std::string e = error_of([&] {
    exp::train_run(small("point-maze", 200, {"env.max_episode_steps=200", "phi.hidden=8"}, 5), bad);
  });
  EXPECT_NE(e.find("--init-from " + src.string() + ", a lesson run on point-maze to 600 steps"),
            std::string::npos) << e;
  EXPECT_NE(e.find("phi.params"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(bad.out));
  fs::remove_all(src);
  fs::remove_all(o.out);
}


TEST(Trainer, LoadPartTakesThatPartAndNothingElse) {
  const auto config = small("point-maze", 2000, {"env.max_episode_steps=200", "phi.start_episode=0",
                                                 "high.random_episodes=0", "high.batch=8"});
  hrl::Trainer t(config);
  t.train_episode();
  io::Archive a, b;
  t.save(a);
  t.train_episode();
  t.train_episode();
  t.save(b);
  EXPECT_EQ(t.parts(), (std::vector<std::string>{"phi", "low", "high"}));
  for (const std::string part : {"phi", "low", "high"}) {
    hrl::Trainer mixed(config);
    mixed.load(a);
    mixed.load_part(b, part);
    io::Archive got;
    mixed.save(got);
    int from_b = 0;
    for (const auto& key : got.keys()) {
      const bool in_part = key.starts_with(part + ".");  // not low_replay.* or high_replay.*
      EXPECT_EQ(got.raw(key), (in_part ? b : a).raw(key)) << part << ": " << key;
      if (in_part && a.raw(key) != b.raw(key)) ++from_b;
    }
    EXPECT_GT(from_b, 0) << part << " did not change between the checkpoints: the test has no teeth";
  }
  const auto e = error_of([&] { t.load_part(b, "mid"); });
  EXPECT_NE(e.find("no part 'mid'"), std::string::npos) << e;
  EXPECT_NE(e.find("phi, low, high"), std::string::npos) << e;
}

}  // namespace
}  // namespace lesson
