// A robot in a maze with a goal (environments.md 2-3): the reference's
// TimeLimit(GoalWrapper(MazeEnv(robot))) in one class.
#pragma once

#include <mujoco/mujoco.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/envs/maze/layout.h"
#include "lesson/envs/maze/mjcf.h"
#include "lesson/envs/maze/robot.h"
#include "lesson/envs/maze/top_down.h"

namespace lesson::envs::maze {

// What a user sets of a maze task (the env.* keys beside the common ones), bound here beside
// the maze's code; the registry turns them into a MazeEnvConfig.
struct MazeOptions {
  double scaling = 0.0;       // 0: the task's own (4; 2 for ant-fourrooms)
  bool top_down_fold = true;  // Quirk E6
  RobotOptions robot;
  MjcfOptions mjcf;

  void bind(OptionBinder& binder);  // env.maze_scaling, env.top_down_fold, then the robot's and the model's
};

struct MazeEnvConfig {
  std::string name;
  std::string layout = "maze1";
  std::string robot = "ant";  // ant | point
  double scaling = 4.0;
  bool images = false;  // x, y zeroed and the 75-value top-down view appended
  GoalMode goal_mode = GoalMode::kTrain;
  int max_episode_steps = 500;
  double success_distance = 1.5;
  double reward_scale = 0.1;  // reward = -reward_scale * distance ("dense")
  bool top_down_fold = true;  // Quirk E6
  RobotOptions robot_options;
  MjcfOptions mjcf_options;
};

class MazeEnv final : public GoalEnv {
 public:
  explicit MazeEnv(MazeEnvConfig config);
  ~MazeEnv() override;
  MazeEnv(const MazeEnv&) = delete;
  MazeEnv& operator=(const MazeEnv&) = delete;

  const MazeEnvConfig& config() const { return config_; }
  const Layout& layout() const { return layout_; }
  const Robot& robot() const { return *robot_; }
  const std::string& mjcf() const { return mjcf_; }
  const mjModel* model() const { return model_; }
  mjData* data() { return data_; }
  const std::vector<double>& goal() const { return goal_; }

  // For tests and tools: place the goal, or rewrite the state through data() and then call
  // refresh() to recompute the observation, reward and success.
  void set_goal(const std::vector<double>& goal);
  std::pair<double, bool> refresh();

  // qpos index of each movable block's joints (x, y, z; -1 where the block lacks that axis).
  struct BlockJoints {
    int body = -1;
    int qpos_x = -1, qpos_y = -1, qpos_z = -1;
  };
  const std::vector<BlockJoints>& blocks() const { return blocks_; }

  double compute_reward(std::span<const float> achieved,
                        std::span<const float> desired) const override;
  void to_replay_action(std::span<float> action) const override {
    robot_->to_replay_action(action);
  }

 protected:
  void reset_impl() override;
  std::pair<double, bool> step_impl(std::span<const float> action) override;

 private:
  void sample_goal();
  void write_obs();
  std::pair<double, bool> goal_outcome() const;

  MazeEnvConfig config_;
  Layout layout_;
  std::unique_ptr<Robot> robot_;
  std::string mjcf_;
  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
  TopDownView view_;
  int torso_body_ = -1;
  std::vector<BlockJoints> blocks_;
  std::vector<double> blocks_xy_;  // scratch for the view
  std::vector<double> goal_;
};

// Compiles an MJCF document held in memory; throws with MuJoCo's message on failure.
mjModel* compile_mjcf(const std::string& xml, const std::string& name);

}  // namespace lesson::envs::maze
