// The low-level learner behind one interface: the reference's DDPG-style learner or the
// paper's SAC (spec algorithm.md 2.6, Appendix B). Owns its batch building: rewards and
// terminal flags are recomputed at sample time from the stored (stale) phi values (Quirk 1).
#pragma once

#include <memory>
#include <span>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/sac.h"

namespace lesson::io {
class Archive;
}

namespace lesson::hrl {

// The reference's low-level learning-rate schedule (spec algorithm.md 2.4 step 1): the base
// rate halved every `every` episodes, base * 0.5^floor(episode / every); every <= 0: never.
double decayed_lr(double base, long episode, int every);

// The low level's reward and terminal flag for one stored transition (spec 2.6): with
// d = ||ag_{t+1} - g_t|| (both as stored at collection time, Quirk 1), r = -coeff * d, and the
// transition is terminal (not_done = 0) when d <= done_distance.
struct LowReward {
  float reward, not_done;
};
LowReward low_reward(std::span<const float> next_ag, std::span<const float> goal, double coeff,
                     double done_distance);

class LowLevel {
 public:
  LowLevel(int obs_dim, int goal_dim, int act_dim, double action_max, const LowSection& config,
           Rng& init_rng);

  // explore: the reference's Gaussian + epsilon-random noise (ddpg) or a policy draw (sac).
  void act(std::span<const float> obs, std::span<const float> goal, bool explore, Rng& rng,
           std::span<float> action);

  // One update from the episode buffer; index = position within the burst (target schedule).
  rl::LowLosses update(const rl::EpisodeReplay& replay, int index, Rng& replay_rng, Rng& sac_rng);
  // Learning-rate schedule: at each multiple of lr_decay_every, the actor's and the critic's
  // rates become decayed_lr of their own base rates (ddpg; spec 2.4 step 1).
  void start_episode(long episode);

  void save(io::Archive& ar, const std::string& prefix);
  void load(const io::Archive& ar, const std::string& prefix);
  // Transfer (spec 2.11, 5.5): the policy (and optionally the critic) from another run; targets
  // synced to the loaded weights, optimizers fresh.
  void load_transfer(const io::Archive& ar, const std::string& prefix, bool with_critic);

  rl::Ddpg* ddpg() { return ddpg_.get(); }
  rl::Sac* sac() { return sac_.get(); }
  int64_t macs_per_update() const;
  void use_onednn(bool on) { if (ddpg_) ddpg_->use_onednn(on); else sac_->use_onednn(on); }
  // Hand-written passes (raw_mlp.h) for acting and updates, and the second thread they may use.
  void use_raw(bool on, concurrency::Worker* worker) {
    raw_ = on;
    worker_ = worker;
    if (ddpg_) ddpg_->use_raw(on);
    if (sac_) sac_->use_raw(on);
  }

  // Draws a batch and computes its rewards and terminal flags (what update() learns from).
  void build_batch(const rl::EpisodeReplay& replay, Rng& rng);
  const rl::EpisodeReplay::TransitionBatch& batch() const { return sampled_; }
  const std::vector<float>& batch_reward() const { return reward_; }
  const std::vector<float>& batch_not_done() const { return not_done_; }

 private:

  LowSection config_;
  int obs_dim_, goal_dim_, act_dim_;
  double action_max_;
  std::unique_ptr<rl::Ddpg> ddpg_;
  std::unique_ptr<rl::Sac> sac_;
  rl::EpisodeReplay::TransitionBatch sampled_;
  std::vector<float> reward_, not_done_, input_, obs_goal_, next_obs_goal_;
  bool raw_ = false;
  concurrency::Worker* worker_ = nullptr;
};

}  // namespace lesson::hrl
