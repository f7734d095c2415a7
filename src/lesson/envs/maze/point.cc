// The Point (environments.md 6): a sphere with a heading, moved kinematically ("teleport"
// control) and then by one physics step; walls are enforced by the manual revert.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "lesson/envs/maze/layout.h"
#include "lesson/envs/maze/robot.h"

namespace lesson::envs::maze {
namespace {

class Point final : public Robot {
 public:
  explicit Point(const RobotOptions& o) : options_(o) {}
  std::string name() const override { return "point"; }

  std::string mjcf_compiler_option_default(bool stiff_contacts) const override {
    return fmt::format(R"(  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.02" integrator="RK4"/>
  <default>
    <joint limited="false" armature="0" damping="0"/>
    <geom condim="3" conaffinity="0" margin="0" friction="1 0.5 0.5" density="100" rgba="0.8 0.6 0.4 1"{}/>
  </default>
)",
                       stiff_contacts ? " solimp=\"0.995 0.995 0.01\"" : "");
  }

  std::string mjcf_floor() const override {
    return R"(    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" conaffinity="1" condim="3" rgba="0.8 0.9 0.8 1"/>
)";
  }

  std::string mjcf_torso(double torso_z) const override {
    // The sphere stays exactly tangent to the floor (centre 0.5, radius 0.5): environments.md 13.
    return fmt::format(R"(    <body name="torso" pos="0 0 {}">
      <geom name="pointbody" type="sphere" size="0.5" pos="0 0 0.5"/>
      <geom name="pointarrow" type="box" size="0.5 0.1 0.1" pos="0.6 0 0.5"/>
      <joint name="ballx" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="bally" type="slide" axis="0 1 0" pos="0 0 0"/>
      <joint name="rot" type="hinge" axis="0 0 1" pos="0 0 0"/>
    </body>
)",
                       torso_z);
  }

  std::string mjcf_actuators() const override {
    // Dummies that define the nominal action space; controls are never written.
    return R"(  <actuator>
    <motor joint="ballx" ctrllimited="true" ctrlrange="-1 1" gear="1"/>
    <motor joint="rot" ctrllimited="true" ctrlrange="-0.25 0.25" gear="1"/>
  </actuator>
)";
  }

  double torso_start_height() const override { return 0.0; }
  int qpos_dim() const override { return 3; }
  int qvel_dim() const override { return 3; }
  // (x, y, heading, vx, vy, heading rate); with point_heading_sincos the heading is (cos, sin).
  int obs_dim() const override { return options_.point_heading_sincos ? 7 : 6; }
  std::vector<double> action_low() const override {
    return {-1.0, options_.point_clip_turn ? -kNominalTurn : -1.0};
  }
  // Quirk E3: the agent bounds both dims by action_max = 1 and the env never clips the turn.
  std::vector<double> action_high() const override {
    return {1.0, options_.point_clip_turn ? kNominalTurn : 1.0};
  }
  double action_max() const override { return 1.0; }
  int frame_skip() const override { return 1; }

  void bind(const mjModel* m) override {}

  void reset(const mjModel* m, mjData* d, Rng& rng) const override {
    noisy_reset(m, d, rng, options_.reset_noise_scale, 3, 3);
  }

  void step(const mjModel* m, mjData* d, std::span<const float> action,
            const Layout& layout) const override {
    const double x0 = d->qpos[0], y0 = d->qpos[1];
    double turn = action[1];
    if (options_.point_clip_turn) turn = std::clamp(turn, -kNominalTurn, kNominalTurn);
    const double heading = d->qpos[2] + turn;  // no wrapping (E4)
    const double forward = 0.2 * action[0];
    d->qpos[0] = std::clamp(x0 + forward * std::cos(heading), -100.0, 100.0);
    d->qpos[1] = std::clamp(y0 + forward * std::sin(heading), -100.0, 100.0);
    d->qpos[2] = heading;
    mj_forward(m, d);  // qvel kept as it is
    mj_step(m, d);     // zero controls
    if (layout.in_wall(d->qpos[0], d->qpos[1])) {  // manual revert of xy only (environments.md 3.5)
      d->qpos[0] = x0;
      d->qpos[1] = y0;
      mj_forward(m, d);
    }
  }

  void observe(const mjData* d, float* out) const override {
    out[0] = static_cast<float>(d->qpos[0]);
    out[1] = static_cast<float>(d->qpos[1]);
    int i = 2;
    if (options_.point_heading_sincos) {
      out[i++] = static_cast<float>(std::cos(d->qpos[2]));
      out[i++] = static_cast<float>(std::sin(d->qpos[2]));
    } else {
      out[i++] = static_cast<float>(d->qpos[2]);
    }
    for (int j = 0; j < 3; ++j) out[i++] = static_cast<float>(d->qvel[j]);
  }

  void to_replay_action(std::span<float> action) const override {
    if (options_.point_scale_stored_action) action[0] *= 0.2f;  // Quirk E2
  }

 private:
  static constexpr double kNominalTurn = 0.25;
  RobotOptions options_;
};

}  // namespace

std::unique_ptr<Robot> make_point(const RobotOptions& options) {
  return std::make_unique<Point>(options);
}

}  // namespace lesson::envs::maze
