// The high level (algorithm.md 2.5): a SAC over x = s ⊕ G that, every c steps, picks
// delta, an offset in the subgoal space (uniformly random for the first random_episodes
// episodes); the subgoal is phi(s_t) + delta, clipped. It learns from transitions
// (x_t, delta_t, the env rewards summed over the interval, x_{t+c}, not done).
#pragma once

#include <optional>
#include <span>

#include "lesson/concurrency/worker.h"
#include "lesson/hrl/config.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/sac.h"
#include "lesson/rl/state.h"

namespace lesson::hrl {

// The absolute subgoal: base + delta, each coordinate clipped to [-clip, clip] (SUBGOAL_RANGE).
void absolute_subgoal(std::span<const float> base, std::span<const float> delta, double clip,
                      std::span<float> subgoal);

class HighLevel {
 public:
  // input_dim = |s| + |G|, k = the subgoal space's dimension, T = the episode length.
  HighLevel(int input_dim, int k, int T, const HighSection& config, Rng& init_rng);

  // delta for a decision of training episode `episode`: random (explore_rng) before
  // random_episodes, a policy draw (sac_rng) after.
  void choose(std::span<const float> x, long episode, Rng& explore_rng, Rng& sac_rng,
              std::span<float> delta);
  // The deterministic delta, as evaluation picks it.
  void act_greedy(std::span<const float> x, Rng& sac_rng, std::span<float> delta) {
    sac_.act(x, delta, /*deterministic=*/true, sac_rng);
  }
  void store(std::span<const float> x, std::span<const float> delta, float reward,
             std::span<const float> next_x, bool done) {
    replay_.push(x, delta, reward, next_x, done ? 0.f : 1.f);
  }
  // One SAC update on a batch from its buffer, once the buffer holds more than a batch.
  std::optional<rl::SacLosses> update(Rng& replay_rng, Rng& sac_rng, concurrency::Worker* worker);

  // Its networks and optimizers under high.*, its buffer under high_replay.*.
  void state(rl::StateIo& io);
  // The learner alone (high.*), without the buffer.
  void learner_state(rl::StateIo& io);
  int64_t macs_per_update() const { return int64_t{config_.batch} * sac_.macs_per_update_row(); }
  void use_raw(bool on) { sac_.use_raw(on); }
  void use_onednn(bool on) { sac_.use_onednn(on); }
  rl::Sac& sac() { return sac_; }

 private:
  HighSection config_;
  rl::Sac sac_;
  rl::TransitionReplay replay_;
  rl::TransitionReplay::Batch sampled_;
};

}  // namespace lesson::hrl
