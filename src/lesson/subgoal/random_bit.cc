#include "lesson/subgoal/random_bit.h"

namespace lesson::subgoal {

std::unique_ptr<Space> make_random_bit(int obs_dim, Rng& init_rng) {
  const int index = static_cast<int>(init_rng.below(obs_dim));
  return std::make_unique<FixedFeatures>("random-bit", obs_dim, std::vector<int>{index});
}

}  // namespace lesson::subgoal
