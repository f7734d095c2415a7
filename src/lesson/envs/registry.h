// The paper's environments by name, and the options every one of them accepts.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/util/options.h"

namespace lesson::envs {

// Options common to all environments; each key documented in bind(). Defaults reproduce the
// reference implementation, quirks included (spec environments.md 12).
struct EnvOptions {
  std::string goal_mode = "train";  // train: sampled goals; eval: the fixed hard goal
  double maze_scaling = 0.0;        // 0: the task's own (4; 2 for ant-fourrooms)
  int max_episode_steps = 0;        // 0: the task's own (500; 1000 four rooms; n + 10 NChain)
  double reset_noise_scale = 0.1;
  bool ant_collision_revert = false;      // E1
  bool point_scale_stored_action = true;  // E2
  bool point_clip_turn = false;           // E3
  bool point_heading_sincos = false;      // E4: the reference observes the raw, unbounded heading
  bool ant_standing_init = false;         // E5
  bool top_down_fold = true;              // E6
  bool block_solimp_all_geoms = true;     // E8
  int nchain_n = 64;
  double nchain_slip = 0.1;

  void bind(OptionBinder& binder);
  GoalMode mode() const { return goal_mode == "eval" ? GoalMode::kEval : GoalMode::kTrain; }
};

const std::vector<std::string>& env_names();
bool is_maze_env(const std::string& name);

// Throws std::invalid_argument listing the valid names for an unknown one.
std::unique_ptr<GoalEnv> make_env(const std::string& name, const EnvOptions& options = {});

}  // namespace lesson::envs
