// The Ant (environments.md 5): a sphere torso with four three-segment legs, 8 motors,
// frame_skip 10 on a 0.02 s RK4 step.
#include <fmt/format.h>

#include <algorithm>

#include "lesson/envs/maze/layout.h"
#include "lesson/envs/maze/robot.h"

namespace lesson::envs::maze {
namespace {

struct Leg {
  const char* body;
  int ux, uy;
  const char* hip_geom;
  const char* ankle_geom;
  const char* ankle_axis;
  const char* ankle_range;
};

// Leg k = 1..4 (environments.md 5.1 table).
constexpr Leg kLegs[4] = {
    {"front_left_leg", +1, +1, "left_leg_geom", "left_ankle_geom", "-1 1 0", "30 70"},
    {"front_right_leg", -1, +1, "right_leg_geom", "right_ankle_geom", "1 1 0", "-70 -30"},
    {"back_leg", -1, -1, "back_leg_geom", "third_ankle_geom", "-1 1 0", "-70 -30"},
    {"right_back_leg", +1, -1, "rightback_leg_geom", "fourth_ankle_geom", "1 1 0", "30 70"},
};

// The standing pose of ant.xml's custom init_qpos (used only with ant_standing_init, E5).
constexpr double kStandingInit[15] = {0, 0, 0.55, 1, 0, 0, 0, 0, 1, 0, -1, 0, -1, 0, 1};

class Ant final : public Robot {
 public:
  explicit Ant(const RobotOptions& o) : options_(o) {}
  std::string name() const override { return "ant"; }

  std::string mjcf_compiler_option_default(bool stiff_contacts) const override {
    return fmt::format(R"(  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.02" integrator="RK4"/>
  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom condim="3" conaffinity="0" margin="0.01" friction="1 0.5 0.5" solref="0.02 1" solimp="{}" density="5.0" rgba="0.8 0.6 0.4 1"/>
  </default>
)",
                       stiff_contacts ? "0.995 0.995 0.01" : "0.8 0.8 0.01");
  }

  std::string mjcf_floor() const override {
    return R"(    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" conaffinity="1" condim="3" rgba="0.8 0.9 0.8 1"/>
)";
  }

  std::string mjcf_torso(double torso_z) const override {
    std::string s = fmt::format(R"(    <body name="torso" pos="0 0 {}">
      <geom name="torso_geom" type="sphere" size="0.25" pos="0 0 0"/>
      <joint name="root" type="free" limited="false" armature="0" damping="0" margin="0.01" pos="0 0 0"/>
)",
                                torso_z);
    for (int k = 0; k < 4; ++k) {
      const Leg& l = kLegs[k];
      const double x1 = 0.2 * l.ux, y1 = 0.2 * l.uy, x2 = 0.4 * l.ux, y2 = 0.4 * l.uy;
      s += fmt::format(R"(      <body name="{0}" pos="0 0 0">
        <geom name="aux_{1}_geom" type="capsule" size="0.08" fromto="0 0 0 {2} {3} 0"/>
        <body name="aux_{1}" pos="{2} {3} 0">
          <joint name="hip_{1}" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="{4}" type="capsule" size="0.08" fromto="0 0 0 {2} {3} 0"/>
          <body pos="{2} {3} 0">
            <joint name="ankle_{1}" type="hinge" pos="0 0 0" axis="{6}" range="{7}"/>
            <geom name="{5}" type="capsule" size="0.08" fromto="0 0 0 {8} {9} 0"/>
          </body>
        </body>
      </body>
)",
                       l.body, k + 1, x1, y1, l.hip_geom, l.ankle_geom, l.ankle_axis,
                       l.ankle_range, x2, y2);
    }
    s += "    </body>\n";
    return s;
  }

  std::string mjcf_actuators() const override {
    std::string s = "  <actuator>\n";
    for (int k : {4, 1, 2, 3})  // the reference's actuator order
      for (const char* joint : {"hip", "ankle"})
        s += fmt::format(
            "    <motor joint=\"{}_{}\" ctrllimited=\"true\" ctrlrange=\"-16 16\" gear=\"1\"/>\n",
            joint, k);
    s += "  </actuator>\n";
    return s;
  }

  double torso_start_height() const override { return 0.75; }
  int qpos_dim() const override { return 15; }
  int qvel_dim() const override { return 14; }
  int obs_dim() const override { return 29; }
  std::vector<double> action_low() const override { return std::vector<double>(8, -16.0); }
  std::vector<double> action_high() const override { return std::vector<double>(8, 16.0); }
  double action_max() const override { return 16.0; }
  static constexpr int kFrameSkip = 10;  // MuJoCo steps per env step
  int frame_skip() const override { return kFrameSkip; }

  void bind(const mjModel* m) override {}

  void reset(const mjModel* m, mjData* d, Rng& rng) const override {
    double init[15];
    const double* init_ptr = nullptr;
    if (options_.ant_standing_init) {
      std::copy(std::begin(kStandingInit), std::end(kStandingInit), init);
      init[2] += m->qpos0[2] - torso_start_height();  // keep the elevation of Fall
      init_ptr = init;
    }
    noisy_reset(m, d, rng, options_.reset_noise_scale, 15, 14, init_ptr);
  }

  void step(const mjModel* m, mjData* d, std::span<const float> action,
            const Layout& layout) const override {
    const double x0 = d->qpos[0], y0 = d->qpos[1];
    for (int i = 0; i < 8; ++i) d->ctrl[i] = action[i];
    for (int k = 0; k < kFrameSkip; ++k) mj_step(m, d);
    // Quirk E1: the reference's revert writes back the current position (a no-op); walls stop
    // the Ant only by contact. The option makes the revert real.
    if (options_.ant_collision_revert && layout.in_wall(d->qpos[0], d->qpos[1])) {
      d->qpos[0] = x0;
      d->qpos[1] = y0;
      mj_forward(m, d);
    }
  }

  void observe(const mjData* d, float* out) const override {
    for (int i = 0; i < 15; ++i) out[i] = static_cast<float>(d->qpos[i]);
    for (int i = 0; i < 14; ++i) out[15 + i] = static_cast<float>(d->qvel[i]);
  }

 private:
  RobotOptions options_;
};

}  // namespace

std::unique_ptr<Robot> make_ant(const RobotOptions& options) {
  return std::make_unique<Ant>(options);
}

void noisy_reset(const mjModel* m, mjData* d, Rng& rng, double scale, int robot_nq, int robot_nv,
                 const double* init_qpos_robot) {
  mj_resetData(m, d);  // qpos = qpos0, qvel = 0, time 0, blocks at their initial positions
  for (int i = 0; i < m->nq; ++i) {
    const double base = (init_qpos_robot && i < robot_nq) ? init_qpos_robot[i] : m->qpos0[i];
    const double noise = rng.uniform(-scale, scale);
    d->qpos[i] = i < robot_nq ? base + noise : m->qpos0[i];
  }
  for (int i = 0; i < m->nv; ++i) {
    const double noise = scale * rng.normal();
    d->qvel[i] = i < robot_nv ? noise : 0.0;
  }
  mj_forward(m, d);
}

}  // namespace lesson::envs::maze
