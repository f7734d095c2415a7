#include "lesson/exp/env_rollout.h"

#include <algorithm>
#include <chrono>

#include "lesson/envs/nchain.h"
#include "lesson/envs/random_actions.h"

namespace lesson::exp {

double RandomRollout::steps_per_s() const { return steps / std::max(seconds, 1e-9); }

RandomRollout random_rollout(envs::GoalEnv& env, long steps, uint64_t seed) {
  using Clock = std::chrono::steady_clock;
  envs::RandomActions actions(env.spec().action, seed + 1);
  env.reset(seed);
  RandomRollout r;
  r.steps = steps;
  const auto t0 = Clock::now();
  for (long t = 0; t < steps; ++t) {
    const envs::Step step = env.step(actions.next());
    r.reward_sum += step.reward;
    r.successes += step.success;
    // A new episode where this one ended: at the time limit, or at a success that ends it
    // (mazes), as lesson.GoalEnv, which refuses a step after the end, needs it.
    const bool ended = step.truncated || (step.success && env.spec().success_ends_episode);
    if (ended && t + 1 < steps) {
      env.reset();
      ++r.episodes;
    }
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  if (auto* chain = dynamic_cast<envs::NChain*>(&env)) {
    r.final_position = {static_cast<double>(chain->state())};
    r.coverage = chain->coverage();
  } else {
    const auto& ag = env.obs().achieved_goal;
    r.final_position.assign(ag.begin(), ag.end());
  }
  return r;
}

}  // namespace lesson::exp
