// The paper's environments by name, and the options every one of them accepts.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/nchain.h"
#include "lesson/util/options.h"

namespace lesson::envs {

// Every environment's options, each declared and documented beside its environment's code
// (maze::MazeOptions with its robot's and model's, NChainOptions) under one flat env.* key
// namespace; only the goal mode and the episode length are common. Defaults reproduce the
// reference implementation, quirks included (environments.md 12).
struct EnvOptions {
  std::string goal_mode = "train";  // train: sampled goals; eval: the fixed hard goal
  int max_episode_steps = 0;        // 0: the task's own (500; 1000 four rooms; n + 10 NChain)
  maze::MazeOptions maze;
  NChainOptions nchain;

  void bind(OptionBinder& binder);
  GoalMode mode() const { return goal_mode == "eval" ? GoalMode::kEval : GoalMode::kTrain; }
};

const std::vector<std::string>& env_names();
bool is_maze_env(const std::string& name);

// Throws std::invalid_argument listing the valid names for an unknown one.
std::unique_ptr<GoalEnv> make_env(const std::string& name, const EnvOptions& options = {});

}  // namespace lesson::envs
