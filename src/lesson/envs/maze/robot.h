// A robot that walks a maze: its MJCF, its step, its observation and its reset noise.
// Ant (ant.cc) and Point (point.cc) implement it; MazeEnv builds the maze around either.
#pragma once

#include <mujoco/mujoco.h>

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "lesson/util/options.h"
#include "lesson/util/rng.h"

namespace lesson::envs::maze {

class Layout;

struct RobotOptions {
  double reset_noise_scale = 0.1;     // qpos += U(-scale, scale), qvel = scale * N(0, 1)
  bool ant_collision_revert = false;  // Quirk E1: the reference's Ant revert is a no-op
  bool ant_standing_init = false;     // Quirk E5: the reference starts from qpos0, not init_qpos
  bool point_clip_turn = false;       // Quirk E3: the reference never clips the Point's turn
  bool point_heading_sincos = false;  // Quirk E4: the reference observes the raw heading
  bool point_scale_stored_action = true;  // Quirk E2: replay stores 0.2 * a0 for the Point

  // Its keys (env.reset_noise_scale, env.ant_*, env.point_*), each documented.
  void bind(OptionBinder& binder);
};

class Robot {
 public:
  virtual ~Robot() = default;
  virtual std::string name() const = 0;

  // MJCF pieces. `stiff_contacts`: the default-class solimp of block layouts (Quirk E8).
  virtual std::string mjcf_compiler_option_default(bool stiff_contacts) const = 0;
  virtual std::string mjcf_floor() const = 0;
  virtual std::string mjcf_torso(double torso_z) const = 0;
  virtual std::string mjcf_actuators() const = 0;
  // Height of the torso body above the (possibly elevated) floor at the start.
  virtual double torso_start_height() const = 0;

  virtual int qpos_dim() const = 0;  // the robot's own qpos entries (first in qpos)
  virtual int qvel_dim() const = 0;
  virtual int obs_dim() const = 0;
  virtual std::vector<double> action_low() const = 0;
  virtual std::vector<double> action_high() const = 0;
  virtual double action_max() const = 0;

  // Called once the model is compiled.
  virtual void bind(const mjModel* model) = 0;
  // Writes the noisy initial state (environments.md 5.4 / 6.3) and runs a forward pass.
  virtual void reset(const mjModel* m, mjData* d, Rng& rng) const = 0;
  // One env step. The layout provides the manual wall test (environments.md 3.5).
  virtual void step(const mjModel* m, mjData* d, std::span<const float> action,
                    const Layout& layout) const = 0;
  virtual void observe(const mjData* d, float* out) const = 0;
  // Physics steps per env step (for the bare-physics benchmark).
  virtual int frame_skip() const = 0;
  virtual void to_replay_action(std::span<float> action) const {}
};

std::unique_ptr<Robot> make_ant(const RobotOptions& options);
std::unique_ptr<Robot> make_point(const RobotOptions& options);

// Shared by both robots: qpos = qpos0 + U(-s, s), qvel = s * N(0, 1) on every entry, then the
// entries past the robot's own (movable blocks) restored to their initial values.
void noisy_reset(const mjModel* m, mjData* d, Rng& rng, double scale, int robot_nq, int robot_nv,
                 const double* init_qpos_robot = nullptr);

}  // namespace lesson::envs::maze
