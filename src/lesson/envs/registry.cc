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
  b.add("maze_scaling", &maze_scaling,
        "world units per maze cell; 0 = the task's own (4, or 2 for ant-fourrooms)", 0.0, 16.0);
  b.add("max_episode_steps", &max_episode_steps, "episode length; 0 = the task's own", 0,
        1000000);
  b.add("reset_noise_scale", &reset_noise_scale,
        "reset noise: qpos += U(-s, s), qvel = s * N(0, 1)", 0.0, 10.0);
  b.add("ant_collision_revert", &ant_collision_revert,
        "E1: revert the Ant's xy when it ends a step in a wall cell (the reference's revert is a "
        "no-op for the Ant)");
  b.add("point_scale_stored_action", &point_scale_stored_action,
        "E2: the Point's replayed action has its first entry scaled by 0.2, as the reference's "
        "agent stores it (the flat methods sac, emi and dco default to false)");
  b.add("point_clip_turn", &point_clip_turn,
        "E3: clip the Point's turn to its nominal +-0.25 (the reference allows +-1)");
  b.add("point_heading_sincos", &point_heading_sincos,
        "E4: the Point observes its heading as (cos, sin), 7 dims (the reference observes the raw, "
        "unbounded angle, which a learned phi can follow instead of the position)");
  b.add("ant_standing_init", &ant_standing_init,
        "E5: start the Ant from ant.xml's standing init_qpos (the reference uses qpos0)");
  b.add("top_down_fold", &top_down_fold,
        "E6: the reference's top-down indexing, which folds far objects into row/column 0");
  b.add("block_solimp_all_geoms", &block_solimp_all_geoms,
        "E8: in block layouts the stiffer solimp applies to every geom (false: blocks only)");
  b.add("nchain_n", &nchain_n, "NChain length", 2, 1 << 20);
  b.add("nchain_slip", &nchain_slip, "NChain probability that an action is negated", 0.0, 1.0);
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
      // The authors' successor code trains Ant FourRoom at scaling 2 (spec 4.5).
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
    NChainOptions n;
    n.n = o.nchain_n;
    n.slip = o.nchain_slip;
    n.max_episode_steps = o.max_episode_steps;
    return std::make_unique<NChain>(n);
  }
  for (const auto& t : maze_tasks()) {
    if (t.name != name) continue;
    maze::MazeEnvConfig c;
    c.name = t.name;
    c.layout = t.layout;
    c.robot = t.robot;
    c.scaling = o.maze_scaling > 0 ? o.maze_scaling : t.scaling;
    c.images = t.images;
    c.goal_mode = o.mode();
    c.max_episode_steps = o.max_episode_steps > 0 ? o.max_episode_steps : t.max_episode_steps;
    c.top_down_fold = o.top_down_fold;
    c.robot_options.reset_noise_scale = o.reset_noise_scale;
    c.robot_options.ant_collision_revert = o.ant_collision_revert;
    c.robot_options.ant_standing_init = o.ant_standing_init;
    c.robot_options.point_clip_turn = o.point_clip_turn;
    c.robot_options.point_heading_sincos = o.point_heading_sincos;
    c.robot_options.point_scale_stored_action = o.point_scale_stored_action;
    c.mjcf_options.block_solimp_all_geoms = o.block_solimp_all_geoms;
    return std::make_unique<maze::MazeEnv>(std::move(c));
  }
  std::string valid;
  for (const auto& n : env_names()) valid += (valid.empty() ? "" : ", ") + n;
  throw std::invalid_argument(fmt::format("unknown environment '{}'; valid: {}", name, valid));
}

}  // namespace lesson::envs
