#include "lesson/envs/maze/mjcf.h"

#include <fmt/format.h>

#include "lesson/envs/maze/layout.h"
#include "lesson/envs/maze/robot.h"

namespace lesson::envs::maze {

void MjcfOptions::bind(OptionBinder& b) {
  b.add("block_solimp_all_geoms", &block_solimp_all_geoms,
        "E8: in block layouts the stiffer solimp applies to every geom (false: blocks only)");
}

std::string maze_mjcf(const Robot& robot, const Layout& layout, const MjcfOptions& options) {
  const double s = layout.scaling();
  const double h = layout.height_offset();
  const bool stiff_default = layout.has_movable() && options.block_solimp_all_geoms;
  const bool stiff_blocks_only = layout.has_movable() && !options.block_solimp_all_geoms;

  std::string x = fmt::format("<mujoco model=\"{}-{}\">\n", robot.name(), layout.name());
  x += robot.mjcf_compiler_option_default(stiff_default);
  x += "  <worldbody>\n";
  x += robot.mjcf_floor();
  x += robot.mjcf_torso(robot.torso_start_height() + h);

  // Maze geometry after the robot's subtree: static geoms in the world body, one per cell (a
  // separate static body or merged boxes change the contact order, environments.md 14).
  for (int i = 0; i < layout.rows(); ++i)
    for (int j = 0; j < layout.cols(); ++j) {
      const Cell c = layout.at(i, j);
      auto [cx, cy] = layout.center(i, j);
      if (layout.elevated() && c != Cell::kChasm)
        x += fmt::format(
            "    <geom name=\"elevated_{}_{}\" type=\"box\" pos=\"{} {} {}\" size=\"{} {} {}\" "
            "contype=\"1\" conaffinity=\"1\" rgba=\"0.9 0.9 0.9 1\"/>\n",
            i, j, cx, cy, 0.25 * s, 0.5 * s, 0.5 * s, 0.25 * s);
      if (c == Cell::kWall)
        x += fmt::format(
            "    <geom name=\"block_{}_{}\" type=\"box\" pos=\"{} {} {}\" size=\"{} {} {}\" "
            "contype=\"1\" conaffinity=\"1\" rgba=\"0.4 0.4 0.4 1\"/>\n",
            i, j, cx, cy, h + 0.25 * s, 0.5 * s, 0.5 * s, 0.25 * s);
    }
  for (int i = 0; i < layout.rows(); ++i)
    for (int j = 0; j < layout.cols(); ++j) {
      const Cell c = layout.at(i, j);
      if (!is_movable(c)) continue;
      auto [cx, cy] = layout.center(i, j);
      const bool fall = falls(c);
      const double k = fall ? 0.99 : 1.0;
      x += fmt::format("    <body name=\"movable_{}_{}\" pos=\"{} {} {}\">\n", i, j, cx, cy,
                       h + 0.25 * s);
      const std::string range = fall ? fmt::format(" limited=\"true\" range=\"{} {}\"", -s, s)
                                     : std::string(" limited=\"false\"");
      if (moves_x(c))
        x += fmt::format(
            "      <joint name=\"movable_x_{}_{}\" type=\"slide\" pos=\"0 0 0\" axis=\"1 0 0\" "
            "armature=\"0\" damping=\"0\" margin=\"0.01\"{}/>\n",
            i, j, range);
      if (moves_y(c))
        x += fmt::format(
            "      <joint name=\"movable_y_{}_{}\" type=\"slide\" pos=\"0 0 0\" axis=\"0 1 0\" "
            "armature=\"0\" damping=\"0\" margin=\"0.01\"{}/>\n",
            i, j, range);
      if (fall)
        x += fmt::format(
            "      <joint name=\"movable_z_{}_{}\" type=\"slide\" pos=\"0 0 0\" axis=\"0 0 1\" "
            "armature=\"0\" damping=\"0\" margin=\"0.01\" limited=\"true\" range=\"{} 0\"/>\n",
            i, j, -h);
      x += fmt::format(
          "      <geom name=\"movable_{}_{}\" type=\"box\" pos=\"0 0 0\" size=\"{} {} {}\" "
          "mass=\"{}\" contype=\"1\" conaffinity=\"1\"{} rgba=\"0.9 0.1 0.1 1\"/>\n",
          i, j, 0.5 * s * k, 0.5 * s * k, 0.25 * s, fall ? 0.001 : 0.0002,
          stiff_blocks_only ? " solimp=\"0.995 0.995 0.01\"" : "");
      x += "    </body>\n";
    }
  x += "  </worldbody>\n";
  x += robot.mjcf_actuators();
  x += "</mujoco>\n";
  return x;
}

}  // namespace lesson::envs::maze
