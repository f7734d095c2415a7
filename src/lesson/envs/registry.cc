#include "lesson/envs/registry.h"

#include <fmt/format.h>

#include <stdexcept>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/nchain.h"

namespace lesson::envs {

void EnvOptions::bind(OptionBinder& b) {
  b.add("goal_mode", &goal_mode,
        "train: a goal sampled per episode over free floor; eval: the fixed hard goal",
        {"train", "eval"});
  b.add("max_episode_steps", &max_episode_steps, "episode length; 0 = the task's own", 0,
        1000000);
  maze.bind(b);
  nchain.bind(b);
}

namespace {

struct MazeTask {
  std::string name, layout, robot;
  double scaling;
  int max_episode_steps;
  bool images;
};

const std::vector<MazeTask>& maze_tasks() {
  static const std::vector<MazeTask> tasks = {
      {"point-maze", "maze1", "point", 4.0, 500, false},
      {"ant-maze", "maze1", "ant", 4.0, 500, false},
      {"ant-push", "push", "ant", 4.0, 500, false},
      {"ant-fall", "fall", "ant", 4.0, 500, false},
      // The authors' successor code trains Ant FourRoom at scaling 2 (environments.md 4.5).
      {"ant-fourrooms", "fourrooms", "ant", 2.0, 1000, false},
      {"point-maze-img", "maze1", "point", 4.0, 500, true},
      {"ant-maze-img", "maze1", "ant", 4.0, 500, true},
      {"ant-push-img", "push", "ant", 4.0, 500, true},
  };
  return tasks;
}

}  // namespace

const std::vector<std::string>& env_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n{"nchain"};
    for (const auto& t : maze_tasks()) n.push_back(t.name);
    return n;
  }();
  return names;
}

bool is_maze_env(const std::string& name) {
  for (const auto& t : maze_tasks())
    if (t.name == name) return true;
  return false;
}

std::unique_ptr<GoalEnv> make_env(const std::string& name, const EnvOptions& o) {
  if (name == "nchain") {
    NChainOptions n = o.nchain;
    n.max_episode_steps = o.max_episode_steps;
    return std::make_unique<NChain>(n);
  }
  for (const auto& t : maze_tasks()) {
    if (t.name != name) continue;
    maze::MazeEnvConfig c;
    c.name = t.name;
    c.layout = t.layout;
    c.robot = t.robot;
    c.scaling = o.maze.scaling > 0 ? o.maze.scaling : t.scaling;
    c.images = t.images;
    c.goal_mode = o.mode();
    c.max_episode_steps = o.max_episode_steps > 0 ? o.max_episode_steps : t.max_episode_steps;
    c.top_down_fold = o.maze.top_down_fold;
    c.robot_options = o.maze.robot;
    c.mjcf_options = o.maze.mjcf;
    return std::make_unique<maze::MazeEnv>(std::move(c));
  }
  std::string valid;
  for (const auto& n : env_names()) valid += (valid.empty() ? "" : ", ") + n;
  throw std::invalid_argument(fmt::format("unknown environment '{}'; valid: {}", name, valid));
}

}  // namespace lesson::envs
