// `lesson env rollout`: random actions in an env for a number of steps, a new episode wherever
// one ends (the time limit, or a success that ends it in the mazes), with what a user checks of
// an env: where it ended, the rewards and successes, NChain's coverage, and the speed.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "lesson/envs/goal_env.h"

namespace lesson::exp {

struct RandomRollout {
  long steps = 0, episodes = 1, successes = 0;  // successes: steps that succeeded
  double reward_sum = 0, seconds = 0;
  std::vector<double> final_position;  // the achieved goal (x, y[, z]); NChain: its state
  std::optional<double> coverage;      // NChain only
  double steps_per_s() const;
};

// The env is reset with `seed`; the actions are drawn from seed + 1.
RandomRollout random_rollout(envs::GoalEnv& env, long steps, uint64_t seed);

}  // namespace lesson::exp
