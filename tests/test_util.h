// Helpers shared by the environment tests.
#pragma once

#include <memory>
#include <string>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/registry.h"

namespace lesson::test {

inline std::unique_ptr<envs::maze::MazeEnv> make_maze(const std::string& name,
                                                     envs::EnvOptions options = {}) {
  auto env = envs::make_env(name, options);
  return std::unique_ptr<envs::maze::MazeEnv>(
      dynamic_cast<envs::maze::MazeEnv*>(env.release()));
}

// Puts the robot's torso at (x, y[, z]) at rest and recomputes the observation.
inline std::pair<double, bool> place(envs::maze::MazeEnv& env, double x, double y,
                                     double z = NAN) {
  mjData* d = env.data();
  d->qpos[0] = x;
  d->qpos[1] = y;
  if (!std::isnan(z)) d->qpos[2] = z;
  for (int i = 0; i < env.model()->nv; ++i) d->qvel[i] = 0;
  return env.refresh();
}

}  // namespace lesson::test
