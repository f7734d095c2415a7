// Uniform random actions in an env's action box from their own seeded stream: what
// `lesson env rollout` and `env bench` step with, and what the Python bindings expose so that a
// Python loop can replay the CLI's trajectories exactly.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/util/rng.h"

namespace lesson::envs {

class RandomActions {
 public:
  RandomActions(const BoxSpace& box, uint64_t seed) : box_(box), rng_(seed), a_(box.dim()) {}
  // The next action, valid until the next call.
  std::span<const float> next() {
    for (size_t i = 0; i < a_.size(); ++i)
      a_[i] = static_cast<float>(rng_.uniform(box_.low[i], box_.high[i]));
    return a_;
  }

 private:
  BoxSpace box_;
  Rng rng_;
  std::vector<float> a_;
};

}  // namespace lesson::envs
