// The goal-conditioned environment interface every agent talks to (environments.md 2, 8).
//
// An environment owns its RNG and its output buffers: reset() and step() fill those buffers in
// place and return references to them, so a training loop allocates nothing per step.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "lesson/util/rng.h"

namespace lesson::envs {

struct BoxSpace {
  std::vector<double> low, high;
  size_t dim() const { return low.size(); }
};

// What an agent needs to size itself.
struct EnvSpec {
  std::string name;
  BoxSpace observation;
  BoxSpace achieved_goal;
  BoxSpace desired_goal;
  BoxSpace action;
  double action_max = 1.0;  // the single bound agents scale their outputs by (environments.md 9)
  int max_episode_steps = 0;
  double success_distance = 0.0;  // 0 where success is not a distance (NChain)
  // Maze envs report done at success, so evaluation rollouts stop there; NChain never does.
  bool success_ends_episode = true;
};

struct Obs {
  std::vector<float> observation;
  std::vector<float> achieved_goal;
  std::vector<float> desired_goal;
};

struct Step {
  const Obs* obs;  // the env's own buffer, valid until the next reset or step
  double reward;
  bool success;    // the task's success test on this step
  bool truncated;  // the time limit was reached on this step
};

enum class GoalMode {
  kTrain,  // a fresh goal per episode, sampled as environments.md 2.2 says
  kEval,   // the fixed hard goal (the reference's "Test" env)
};

class GoalEnv {
 public:
  virtual ~GoalEnv() = default;

  const EnvSpec& spec() const { return spec_; }

  // Starts an episode. With a seed, reseeds the env's RNG first; without, continues its stream.
  const Obs& reset(std::optional<uint64_t> seed = std::nullopt);

  // Advances one env step. action.size() must equal spec().action.dim().
  Step step(std::span<const float> action);

  int elapsed_steps() const { return elapsed_steps_; }
  const Obs& obs() const { return obs_; }
  Rng& rng() { return rng_; }

  // The action as the reference stores it in replay after the step (Quirk E2: the Point env
  // scales the caller's array in place). Identity for every other env.
  virtual void to_replay_action(std::span<float> action) const {}

  // The reward of a step that ends with `achieved` as the achieved goal when the goal is
  // `desired` (goal relabelling, Gymnasium's compute_reward). Mazes: -scale * ||achieved -
  // desired||, from the float goals (a step's own reward uses the double-precision position).
  // NChain: the large reward where the achieved state is the goal state, 0 elsewhere; its
  // reward also depends on the action, which this cannot see (environments.md 8).
  virtual double compute_reward(std::span<const float> achieved,
                                std::span<const float> desired) const = 0;

  // State beyond the RNG that must survive a checkpoint (NChain's cumulative visit table).
  virtual std::vector<uint8_t> extra_state() const { return {}; }
  virtual void set_extra_state(const std::vector<uint8_t>& state) {}

 protected:
  virtual void reset_impl() = 0;
  // Fills obs_; returns reward and success.
  virtual std::pair<double, bool> step_impl(std::span<const float> action) = 0;

  EnvSpec spec_;
  Obs obs_;
  Rng rng_;

 private:
  int elapsed_steps_ = 0;
};

}  // namespace lesson::envs
