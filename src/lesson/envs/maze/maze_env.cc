#include "lesson/envs/maze/maze_env.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace lesson::envs::maze {

void RobotOptions::bind(OptionBinder& b) {
  b.add("reset_noise_scale", &reset_noise_scale, "reset noise: qpos += U(-s, s), qvel = s * N(0, 1)", 0.0, 10.0);
  b.add("ant_collision_revert", &ant_collision_revert,
        "E1: revert the Ant's xy when it ends a step in a wall cell (the reference's revert is a "
        "no-op for the Ant)");
  b.add("point_scale_stored_action", &point_scale_stored_action,
        "E2: the Point's replayed action has its first entry scaled by 0.2, as the reference's "
        "agent stores it (the flat methods sac, emi and dco default to false)");
  b.add("point_clip_turn", &point_clip_turn, "E3: clip the Point's turn to its nominal +-0.25 (the reference allows +-1)");
  b.add("point_heading_sincos", &point_heading_sincos,
        "E4: the Point observes its heading as (cos, sin), 7 dims (the reference observes the raw, "
        "unbounded angle, which a learned phi can follow instead of the position)");
  b.add("ant_standing_init", &ant_standing_init,
        "E5: start the Ant from ant.xml's standing init_qpos (the reference uses qpos0)");
}

void MazeOptions::bind(OptionBinder& b) {
  b.add("maze_scaling", &scaling, "world units per maze cell; 0 = the task's own (4, or 2 for ant-fourrooms)", 0.0,
        16.0);
  b.add("top_down_fold", &top_down_fold,
        "E6: the reference's top-down indexing, which folds far objects into row/column 0");
  robot.bind(b);
  mjcf.bind(b);
}

mjModel* compile_mjcf(const std::string& xml, const std::string& name) {
  // MuJoCo 2.2.2 loads XML from a virtual file system; mjVFS is large, so it lives on the heap.
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const std::string file = name + ".xml";
  if (mj_makeEmptyFileVFS(vfs.get(), file.c_str(), static_cast<int>(xml.size())) != 0)
    throw std::runtime_error(fmt::format("{}: could not create the in-memory MJCF file", name));
  const int idx = mj_findFileVFS(vfs.get(), file.c_str());
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char error[1000] = "";
  mjModel* m = mj_loadXML(file.c_str(), vfs.get(), error, sizeof(error));
  mj_deleteVFS(vfs.get());
  if (!m) throw std::runtime_error(fmt::format("{}: MJCF does not compile: {}", name, error));
  return m;
}

namespace {
std::unique_ptr<Robot> make_robot(const std::string& name, const RobotOptions& options) {
  if (name == "ant") return make_ant(options);
  if (name == "point") return make_point(options);
  throw std::invalid_argument(fmt::format("unknown robot '{}'; valid: ant, point", name));
}
}  // namespace

MazeEnv::MazeEnv(MazeEnvConfig config)
    : config_(std::move(config)),
      layout_(Layout::named(config_.layout, config_.scaling)),
      robot_(make_robot(config_.robot, config_.robot_options)),
      mjcf_(maze_mjcf(*robot_, layout_, config_.mjcf_options)),
      view_(layout_, config_.top_down_fold) {
  model_ = compile_mjcf(mjcf_, config_.name);
  data_ = mj_makeData(model_);
  robot_->bind(model_);
  torso_body_ = mj_name2id(model_, mjOBJ_BODY, "torso");

  for (int i = 0; i < layout_.rows(); ++i)
    for (int j = 0; j < layout_.cols(); ++j) {
      if (!is_movable(layout_.at(i, j))) continue;
      BlockJoints b;
      b.body = mj_name2id(model_, mjOBJ_BODY, fmt::format("movable_{}_{}", i, j).c_str());
      auto qpos_of = [&](const char* axis) {
        const int jid =
            mj_name2id(model_, mjOBJ_JOINT, fmt::format("movable_{}_{}_{}", axis, i, j).c_str());
        return jid < 0 ? -1 : model_->jnt_qposadr[jid];
      };
      b.qpos_x = qpos_of("x");
      b.qpos_y = qpos_of("y");
      b.qpos_z = qpos_of("z");
      blocks_.push_back(b);
    }
  for (const auto& b : blocks_)
    if (b.body < 0) throw std::logic_error("movable block body not found");
  blocks_xy_.resize(2 * blocks_.size());

  const int goal_dim = layout_.goal_dim();
  const int obs_dim = robot_->obs_dim() + (config_.images ? TopDownView::kValues : 0);
  spec_.name = config_.name;
  spec_.observation = {std::vector<double>(obs_dim, -INFINITY),
                       std::vector<double>(obs_dim, INFINITY)};
  BoxSpace goal_box{{layout_.x_low(), layout_.y_low()}, {layout_.x_high(), layout_.y_high()}};
  if (goal_dim == 3) {
    goal_box.low.push_back(-INFINITY);
    goal_box.high.push_back(INFINITY);
  }
  spec_.achieved_goal = goal_box;
  spec_.desired_goal = goal_box;
  spec_.action = {robot_->action_low(), robot_->action_high()};
  spec_.action_max = robot_->action_max();
  spec_.max_episode_steps = config_.max_episode_steps;
  spec_.success_distance = config_.success_distance;

  obs_.observation.assign(obs_dim, 0.f);
  obs_.achieved_goal.assign(goal_dim, 0.f);
  obs_.desired_goal.assign(goal_dim, 0.f);
  goal_.assign(goal_dim, 0.0);
}

MazeEnv::~MazeEnv() {
  mj_deleteData(data_);
  mj_deleteModel(model_);
}

void MazeEnv::sample_goal() {
  if (config_.goal_mode == GoalMode::kEval) {
    goal_ = layout_.hard_goal();
    return;
  }
  // Uniform over the interior box, redrawn while it falls on a wall or chasm (environments.md 2.2).
  // Bounded: the free cells are a good part of every layout's box, so a million misses in a
  // row means a broken generator state or layout, not bad luck.
  double x = 0, y = 0;
  for (long tries = 0;; ++tries) {
    if (tries == 1'000'000)
      throw std::runtime_error(fmt::format("{}: no free goal cell in a million draws from x [{}, {}], y [{}, {}]",
                                           spec_.name, layout_.x_low(), layout_.x_high(), layout_.y_low(),
                                           layout_.y_high()));
    x = rng_.uniform(layout_.x_low(), layout_.x_high());
    y = rng_.uniform(layout_.y_low(), layout_.y_high());
    if (layout_.valid_goal(x, y)) break;
  }
  goal_[0] = x;
  goal_[1] = y;
  if (layout_.goal_dim() == 3) goal_[2] = layout_.height_offset() + 0.5;
}

void MazeEnv::set_goal(const std::vector<double>& goal) {
  if (goal.size() != goal_.size())
    throw std::invalid_argument(
        fmt::format("{}: goal has {} entries, expected {}", spec_.name, goal.size(), goal_.size()));
  goal_ = goal;
  write_obs();
}

void MazeEnv::reset_impl() {
  sample_goal();
  robot_->reset(model_, data_, rng_);
  write_obs();
}

std::pair<double, bool> MazeEnv::step_impl(std::span<const float> action) {
  robot_->step(model_, data_, action, layout_);
  write_obs();
  return goal_outcome();
}

std::pair<double, bool> MazeEnv::refresh() {
  mj_forward(model_, data_);
  write_obs();
  return goal_outcome();
}

std::pair<double, bool> MazeEnv::goal_outcome() const {
  // achieved goal = true (unmasked) x, y (and torso z in elevated mazes), from qpos.
  double sq = 0.0;
  for (size_t k = 0; k < goal_.size(); ++k) {
    const double d = data_->qpos[k] - goal_[k];
    sq += d * d;
  }
  const double distance = std::sqrt(sq);
  return {-config_.reward_scale * distance, distance < config_.success_distance};
}

double MazeEnv::compute_reward(std::span<const float> achieved,
                               std::span<const float> desired) const {
  double sq = 0.0;
  for (size_t k = 0; k < achieved.size(); ++k) {
    const double d = static_cast<double>(achieved[k]) - desired[k];
    sq += d * d;
  }
  return -config_.reward_scale * std::sqrt(sq);
}

void MazeEnv::write_obs() {
  float* out = obs_.observation.data();
  robot_->observe(data_, out);
  for (size_t k = 0; k < goal_.size(); ++k) {
    obs_.achieved_goal[k] = static_cast<float>(data_->qpos[k]);
    obs_.desired_goal[k] = static_cast<float>(goal_[k]);
  }
  if (config_.images) {
    for (size_t b = 0; b < blocks_.size(); ++b) {
      blocks_xy_[2 * b] = data_->xpos[3 * blocks_[b].body];
      blocks_xy_[2 * b + 1] = data_->xpos[3 * blocks_[b].body + 1];
    }
    // The torso frame as left by the last physics step (E15), not re-derived from qpos.
    const double* torso = data_->xpos + 3 * torso_body_;
    view_.compute(torso[0], torso[1], blocks_xy_, out + robot_->obs_dim());
    out[0] = out[1] = 0.f;  // the Images mask hides x, y
  }
}

}  // namespace lesson::envs::maze
