// Helpers shared by the tests that train short runs: small presets, fresh directories, the
// CSV logs without their wall-clock columns, a PNG's size; and a column tensor for hand-computed losses.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <utility>
#include <string>
#include <vector>

#include <torch/types.h>

#include "lesson/exp/run.h"
#include "lesson/hrl/agent.h"
#include "lesson/io/archive.h"
#include "lesson/io/csv.h"

namespace lesson::test {

namespace fs = std::filesystem;

// The values as a [n, 1] float tensor.
inline torch::Tensor column(std::vector<float> v) {
  return torch::tensor(v).view({static_cast<int64_t>(v.size()), 1});
}

// Small networks so that a run of a few episodes takes a second or two.
inline hrl::TrainConfig small(const std::string& preset, long steps, std::vector<std::string> sets = {},
                       uint64_t seed = 1) {
  exp::PresetRequest r;
  r.preset = preset;
  r.seed = seed;
  r.steps = steps;
  r.sets = {"low.actor_hidden=32,32", "low.critic_hidden=32,32", "high.hidden=32,32",
            "phi.hidden=16,16", "flat.hidden=32,32", "low.updates_per_episode=20", "eval.interval=3",
            "eval.episodes=2"};
  r.sets.insert(r.sets.end(), sets.begin(), sets.end());
  return exp::resolve_config(r);
}

inline fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("lesson_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

// A PNG's width and height from its IHDR chunk; {0, 0} where the file is not a PNG.
inline std::pair<int, int> png_size(const fs::path& file) {
  std::ifstream png(file, std::ios::binary);
  unsigned char head[24] = {};
  png.read(reinterpret_cast<char*>(head), 24);
  if (png.gcount() != 24 || head[1] != 'P' || head[2] != 'N' || head[3] != 'G') return {0, 0};
  auto be32 = [&](int at) { return (head[at] << 24) | (head[at + 1] << 16) | (head[at + 2] << 8) | head[at + 3]; };
  return {be32(16), be32(20)};
}

// CSV contents without the wall_ columns.
inline std::vector<std::vector<std::string>> comparable(const fs::path& csv) {
  auto rows = io::read_csv(csv);
  std::vector<size_t> keep;
  for (size_t i = 0; i < rows[0].size(); ++i)
    if (!rows[0][i].starts_with("wall_")) keep.push_back(i);
  std::vector<std::vector<std::string>> out;
  for (const auto& r : rows) {
    std::vector<std::string> o;
    for (size_t i : keep) o.push_back(r.at(i));
    out.push_back(o);
  }
  return out;
}

inline exp::TrainResult run(const hrl::TrainConfig& c, const fs::path& dir, long stop_after = -1) {
  exp::TrainOptions o;
  o.out = dir;
  o.progress = false;
  o.stop_after_episodes = stop_after;
  return exp::train_run(c, o);
}

// The resume check of every method: a run killed after `kill_after` episodes and resumed writes
// the same progress.csv, eval.csv and latest checkpoint as the run straight through, and a run of
// another seed (other) differs. Returns the straight run's checkpoint, for checks of its keys.
inline io::Archive expect_resume_continues_exactly(const hrl::TrainConfig& config, const hrl::TrainConfig& other,
                                                   const std::string& name, long kill_after = 5) {
  const auto a = fresh_dir(name + "_a"), b = fresh_dir(name + "_b"), c = fresh_dir(name + "_c");
  run(config, a);
  run(other, c);
  EXPECT_FALSE(run(config, b, kill_after).finished);
  exp::TrainOptions o;
  o.out = b;
  o.resume = true;
  o.progress = false;
  EXPECT_TRUE(exp::train_run(hrl::TrainConfig{}, o).finished);
  EXPECT_EQ(comparable(a / "progress.csv"), comparable(b / "progress.csv"));
  EXPECT_EQ(comparable(a / "eval.csv"), comparable(b / "eval.csv"));
  EXPECT_NE(comparable(a / "progress.csv"), comparable(c / "progress.csv"));
  io::Archive ca = io::Archive::load(exp::RunFiles{a}.latest());
  const io::Archive cb = io::Archive::load(exp::RunFiles{b}.latest());
  EXPECT_EQ(ca.keys(), cb.keys());
  if (ca.keys() == cb.keys()) {
    for (const auto& k : ca.keys()) EXPECT_EQ(ca.raw(k), cb.raw(k)) << k;
  }
  for (const auto& d : {a, b, c}) fs::remove_all(d);
  return ca;
}

// Two agents that must be one run (the same seed on one and on two learner threads): `episodes`
// episodes side by side with the same losses (NaN where neither updated), then every
// checkpoint entry the same bit for bit. Returns the first agent's last episode.
inline hrl::EpisodeStats expect_same_run(hrl::Agent& one, hrl::Agent& two, int episodes, const std::string& label) {
  auto same = [](double x, double y) { return x == y || (std::isnan(x) && std::isnan(y)); };
  hrl::EpisodeStats last;
  for (int i = 0; i < episodes; ++i) {
    const auto a = one.train_episode(), b = two.train_episode();
    EXPECT_EQ(a.names(), b.names()) << label;
    if (a.names() != b.names()) break;
    for (size_t c = 0; c < a.values().size(); ++c)  // every column of the episode's progress.csv row
      EXPECT_TRUE(same(a.values()[c], b.values()[c]))
          << label << " episode " << i << " " << a.columns()[c].name << ": " << a.values()[c] << " " << b.values()[c];
    last = a;
  }
  io::Archive sa, sb;
  one.save(sa);
  two.save(sb);
  EXPECT_EQ(sa.keys(), sb.keys()) << label;
  if (sa.keys() == sb.keys()) {
    for (const auto& k : sa.keys()) EXPECT_EQ(sa.raw(k), sb.raw(k)) << label << " " << k;
  }
  return last;
}

// The images variant of a task (`*-img`: x, y zeroed, a 5x5x3 top-down view appended; spec
// baselines 3.6): `episodes` training episodes that learn (finite losses), then the evaluation
// protocol's rollouts. Returns the last episode.
inline hrl::EpisodeStats expect_runs_on_images(hrl::Agent& agent, int episodes, const std::string& label) {
  EXPECT_TRUE(agent.config().run.env.ends_with("-img")) << label;
  EXPECT_GT(agent.train_env().spec().observation.dim(), 80) << label;
  hrl::EpisodeStats st;
  for (int i = 0; i < episodes; ++i) st = agent.train_episode();
  EXPECT_GT(st.get("low_updates"), 0) << label;
  EXPECT_TRUE(std::isfinite(st.get("low_critic_loss"))) << label;
  const hrl::EvalStats e = agent.evaluate();
  EXPECT_TRUE(std::isfinite(e.hard_final_distance)) << label;
  EXPECT_TRUE(std::isfinite(e.random_final_distance)) << label;
  return st;
}

}  // namespace lesson::test
