// Generates one self-contained MJCF document for a robot in a maze (environments.md 3.3, 14).
#pragma once

#include <string>

#include "lesson/util/options.h"

namespace lesson::envs::maze {

class Layout;
class Robot;

struct MjcfOptions {
  // Quirk E8: block layouts stiffen the default geom class (robot, floor and walls alike).
  // false: keep the robot's softness everywhere and stiffen only the movable blocks.
  bool block_solimp_all_geoms = true;

  void bind(OptionBinder& binder);  // env.block_solimp_all_geoms
};

std::string maze_mjcf(const Robot& robot, const Layout& layout, const MjcfOptions& options = {});

}  // namespace lesson::envs::maze
