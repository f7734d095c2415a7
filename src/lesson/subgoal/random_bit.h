// NChain's random-bit feature (algorithm.md 4.3, Fig. 2b): phi(s) = one coordinate of the binary
// observation, drawn once per run from the run's init stream. The draw is checkpointed with
// the space (FixedFeatures::state).
#pragma once

#include <memory>

#include "lesson/subgoal/fixed_features.h"
#include "lesson/util/rng.h"

namespace lesson::subgoal {

std::unique_ptr<Space> make_random_bit(int obs_dim, Rng& init_rng);

}  // namespace lesson::subgoal
