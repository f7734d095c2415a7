// The reference's low-level learner (algorithm.md 2.6): a deterministic goal-conditioned
// actor and a single critic whose raw output d is read as a distance in steps,
// Q = -(1 - gamma^d) / (1 - gamma). Gradient-norm clipping, coupled critic weight decay.
#pragma once

#include <torch/types.h>

#include <span>
#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/params.h"
#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/concurrency/worker.h"

namespace lesson::rl {

struct DdpgConfig {
  std::vector<int> actor_hidden{400, 400, 400, 400};
  std::vector<int> critic_hidden{400, 400, 400, 400, 400};
  double lr_actor = 2e-4;
  double lr_critic = 2e-4;
  double critic_weight_decay = 1e-5;
  double gamma = 0.99;
  double polyak = 0.99;  // target = polyak * target + (1 - polyak) * online
  double grad_clip = 1.0;
  double action_l2 = 0.0;
  bool distance_transform = true;  // Quirk A15; false: the critic's output is Q itself
};

struct LowBatch {
  torch::Tensor obs, goal, action, reward, next_obs, not_done;  // reward, not_done: [B, 1]
};

// The same batch as raw row-major arrays of n rows (reward, not_done: one value per row).
struct RawLowBatch {
  const float *obs, *goal, *action, *reward, *next_obs, *not_done;
  int n;
};

struct LowLosses {
  double actor = 0, critic = 0, q_mean = 0;
};

class Ddpg {
 public:
  Ddpg(int obs_dim, int goal_dim, int act_dim, double action_max, const DdpgConfig& config,
       Rng& init_rng);

  // mu(s, g) at batch 1, without autograd.
  void act(std::span<const float> obs, std::span<const float> goal, std::span<float> action) const;

  // One update: the actor step (on the critic before its step), then the critic step.
  LowLosses update(const LowBatch& batch);
  // The same update by hand-written passes (raw_mlp.h), with the critic step (target included)
  // on worker's thread beside the actor step where worker is not null. Same mathematics as
  // update() within float rounding; the same bits with or without the worker. soft_update:
  // then soft_update_targets(), each half on its own thread.
  LowLosses update_raw(const RawLowBatch& batch, concurrency::Worker* worker, bool soft_update = false);
  void soft_update_targets();
  void set_lr(double actor_lr, double critic_lr);

  torch::Tensor actor(const torch::Tensor& obs, const torch::Tensor& goal, bool target) const;
  torch::Tensor q(const torch::Tensor& obs, const torch::Tensor& goal, const torch::Tensor& action,
                  bool target) const;
  // The output transform: Q(d) = -(1 - gamma^d) / (1 - gamma).
  torch::Tensor distance_to_q(const torch::Tensor& d) const;

  ParamBuffer& actor_params() { return actor_params_; }
  ParamBuffer& critic_params() { return critic_params_; }
  ParamBuffer& actor_target_params() { return actor_target_params_; }
  ParamBuffer& critic_target_params() { return critic_target_params_; }
  FlatAdam& actor_optimizer() { return actor_adam_; }
  FlatAdam& critic_optimizer() { return critic_adam_; }
  int64_t macs_per_update_row() const;
  // act() by a hand-written pass (raw_mlp.h) instead of LibTorch.
  void use_raw(bool on) { raw_ = on; }
  void use_onednn(bool on) { actor_params_.set_onednn(on); critic_params_.set_onednn(on); actor_target_params_.set_onednn(on); critic_target_params_.set_onednn(on); }

 private:
  DdpgConfig config_;
  int obs_dim_, goal_dim_, act_dim_;
  double action_max_;
  ParamBuffer actor_params_, critic_params_, actor_target_params_, critic_target_params_;
  Mlp actor_, critic_, actor_target_, critic_target_;
  FlatAdam actor_adam_, critic_adam_;

  // update_raw's passes and buffers (reused, so nothing is allocated per update).
  struct Scratch {
    MlpPass actor_target, actor_target_hi, critic_target, actor, critic_mu, critic;
    std::vector<float> xa_t, xc_t, xa, xc_mu, xc, y, g_critic, g_critic_mu, tanh_z, mu, g_z,
        next_action;
    concurrency::Signal critic_free;      // the actor step no longer reads the critic's weights
    concurrency::Signal next_half_ready;  // the actor step's rows of the target action are written
  };
  Scratch s_;
  bool raw_ = false;
  mutable MlpPass act_pass_;
  mutable std::vector<float> act_in_;
};

}  // namespace lesson::rl
