// Helpers shared by the tests that train short runs: small presets, fresh directories, the
// CSV logs without their wall-clock columns.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "lesson/exp/run.h"
#include "lesson/io/csv.h"

namespace lesson::test {

namespace fs = std::filesystem;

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

}  // namespace lesson::test
