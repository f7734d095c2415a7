// The low-level learner behind one interface: the reference's DDPG-style learner or the
// paper's SAC (algorithm.md 2.6, Appendix B).
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/sac.h"
#include "lesson/rl/state.h"

namespace lesson::subgoal {
class Space;
}

namespace lesson::hrl {

// The reference's low-level learning-rate schedule (algorithm.md 2.4 step 1): the base
// rate halved every `every` episodes, base * 0.5^floor(episode / every); every <= 0: never.
double decayed_lr(double base, long episode, int every);

// The low level's reward and terminal flag for one stored transition (algorithm.md 2.6): with
// d = ||ag_{t+1} - g_t|| (both as stored at collection time, Quirk A1), r = -coeff * d, and the
// transition is terminal (not_done = 0) when d <= done_distance.
struct LowReward {
  float reward, not_done;
};
LowReward low_reward(std::span<const float> next_ag, std::span<const float> goal, double coeff,
                     double done_distance);

// The interface the trainer sees. Batch building is shared: the reward and terminal flag are
// recomputed at sample time from the stored (stale) phi values (Quirk A1), or, with
// use_fresh_phi, from phi as it is now; then each learner takes its own step on the batch.
class LowLevel {
 public:
  virtual ~LowLevel() = default;

  // explore: the reference's Gaussian + epsilon-random noise (ddpg) or a policy draw (sac).
  virtual void act(std::span<const float> obs, std::span<const float> goal, bool explore,
                   Rng& rng, std::span<float> action) = 0;
  // One update from the episode buffer; index = position within the burst (target schedule).
  rl::LowLosses update(const rl::EpisodeReplay& replay, int index, Rng& replay_rng, Rng& sac_rng) {
    build_batch(replay, replay_rng);
    return learn(index, sac_rng);
  }
  // Called before each training episode (the learning-rate schedule lives here).
  virtual void start_episode(long episode) {}

  // Its checkpointed state, one list for both directions (rl/state.h).
  virtual void state(rl::StateIo& io) = 0;
  // Transfer (algorithm.md 2.11, 5.5): the policy (and optionally the critic) from another run's
  // state; targets synced to the loaded weights, optimizers fresh.
  virtual void load_transfer(rl::StateIo& io, bool with_critic) = 0;

  virtual int64_t macs_per_update() const = 0;
  virtual void use_onednn(bool on) = 0;
  // Hand-written passes (rl/fast/) for acting and updates, and the second thread they may use.
  virtual void use_raw(bool on, concurrency::Worker* worker) = 0;

  // algorithm.md's option for Quirk A1 (low.fresh_phi): each sampled row's subgoal and achieved goal
  // are recomputed with the current phi before its reward and terminal flag, keeping the
  // interval's delta: g' = clip(phi(s_t0) + (g_t - ag_t0), +-clip) with t0 = c floor(t / c),
  // ag' = phi(s_{t+1}); the learner sees g'. nullptr (the reference): the stored values.
  void use_fresh_phi(const subgoal::Space* space, int c, double clip) {
    fresh_phi_ = space;
    fresh_c_ = c;
    fresh_clip_ = clip;
  }

  // Draws a batch and computes its rewards and terminal flags (what update() learns from).
  void build_batch(const rl::EpisodeReplay& replay, Rng& rng);
  const rl::EpisodeReplay::TransitionBatch& batch() const { return sampled_; }
  const std::vector<float>& batch_reward() const { return reward_; }
  const std::vector<float>& batch_not_done() const { return not_done_; }

 protected:
  LowLevel(int obs_dim, int goal_dim, int act_dim, double action_max, const LowSection& config)
      : config_(config),
        obs_dim_(obs_dim),
        goal_dim_(goal_dim),
        act_dim_(act_dim),
        action_max_(action_max) {}
  // One step on the batch build_batch just drew.
  virtual rl::LowLosses learn(int index, Rng& sac_rng) = 0;

  LowSection config_;
  int obs_dim_, goal_dim_, act_dim_;
  double action_max_;
  rl::EpisodeReplay::TransitionBatch sampled_;
  std::vector<float> reward_, not_done_;
  const subgoal::Space* fresh_phi_ = nullptr;
  int fresh_c_ = 0;
  double fresh_clip_ = 0;
  std::vector<float> fresh_base_;
  bool raw_ = false;
  concurrency::Worker* worker_ = nullptr;
};

// The reference's learner (algorithm.md 2.6): deterministic actor, distance-transformed critic,
// Gaussian + epsilon-random exploration, a halving learning rate.
class DdpgLowLevel final : public LowLevel {
 public:
  DdpgLowLevel(int obs_dim, int goal_dim, int act_dim, double action_max, const LowSection& config,
               Rng& init_rng);
  void act(std::span<const float> obs, std::span<const float> goal, bool explore, Rng& rng,
           std::span<float> action) override;
  // At each multiple of lr_decay_every, the actor's and the critic's rates become decayed_lr of
  // their own base rates (algorithm.md 2.4 step 1).
  void start_episode(long episode) override;
  void state(rl::StateIo& io) override;
  void load_transfer(rl::StateIo& io, bool with_critic) override;
  int64_t macs_per_update() const override;
  void use_onednn(bool on) override { ddpg_.use_onednn(on); }
  void use_raw(bool on, concurrency::Worker* worker) override;
  rl::Ddpg& ddpg() { return ddpg_; }

 private:
  rl::LowLosses learn(int index, Rng& sac_rng) override;
  rl::Ddpg ddpg_;
};

// The paper's low level (Appendix B): SAC over [s, g].
class SacLowLevel final : public LowLevel {
 public:
  SacLowLevel(int obs_dim, int goal_dim, int act_dim, double action_max, const LowSection& config,
              Rng& init_rng);
  void act(std::span<const float> obs, std::span<const float> goal, bool explore, Rng& rng,
           std::span<float> action) override;
  void state(rl::StateIo& io) override;
  void load_transfer(rl::StateIo& io, bool with_critic) override;
  int64_t macs_per_update() const override;
  void use_onednn(bool on) override { sac_.use_onednn(on); }
  void use_raw(bool on, concurrency::Worker* worker) override;
  rl::Sac& sac() { return sac_; }

 private:
  rl::LowLosses learn(int index, Rng& sac_rng) override;
  // The batch's stored (env) actions in the SAC's own units.
  float* learner_actions();
  rl::Sac sac_;
  double to_env_ = 1;  // env action = to_env_ * the SAC's (action_max with low.sac_unit_actions)
  std::vector<float> unit_action_;
  std::vector<float> input_, obs_goal_, next_obs_goal_;
};

// The learner named by config.algo (ddpg | sac).
std::unique_ptr<LowLevel> make_low_level(int obs_dim, int goal_dim, int act_dim, double action_max,
                                         const LowSection& config, Rng& init_rng);

}  // namespace lesson::hrl
