// TD3 as efficient-hrl's TD3Agent runs it (the learner of NOR's two levels; baselines.md 0.4,
// 3.3): twin critics whose action enters the first and the second layer, a tanh actor scaled to
// the action box, target actions smoothed by clipped absolute-unit noise, Huber critic losses,
// and the actor and the targets updated on every policy_delay-th update only.
#pragma once

#include <torch/types.h>

#include <span>
#include <utility>
#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::rl {

struct Td3Config {
  std::vector<int> hidden{300, 300};  // actor and each critic (the critic's action re-enters layer 2)
  double actor_lr = 1e-4, critic_lr = 1e-3;
  double gamma = 0.99;
  double tau = 0.005;         // target smoothing, at each delayed update
  int policy_delay = 2;       // the actor and targets update on every n-th update
  double target_noise = 0.2;  // N(0, sigma^2) on the target action, absolute units ...
  double target_noise_clip = 0.5;  // ... clipped to +-this
  double huber_delta = 1.0;
};

struct Td3Batch {
  torch::Tensor obs, action, reward, next_obs, mask;  // reward, mask: [B, 1]
};

struct Td3Losses {
  double critic = 0, q_mean = 0;
  double actor = 0;  // NaN on updates without an actor step
  bool actor_step = false;
};

class Td3 {
 public:
  Td3(int obs_dim, int act_dim, double action_max, const Td3Config& config, Rng& init_rng);

  // mu(x) at batch 1, without autograd.
  void act(std::span<const float> obs, std::span<float> action) const;
  // One update. y = r + gamma * mask * min(Q1', Q2')(x', clip(mu'(x') + clip(eps, +-c), box)),
  // eps ~ N(0, sigma^2) from rng; both critics' Huber losses summed, one Adam step; on every
  // policy_delay-th update (the first included) then the actor's step on -Q1(x, mu(x)) and the
  // targets' soft update.
  Td3Losses update(const Td3Batch& batch, Rng& rng);

  torch::Tensor actor(const torch::Tensor& obs, bool target = false) const;
  std::pair<torch::Tensor, torch::Tensor> twin_q(const torch::Tensor& obs, const torch::Tensor& action,
                                                 bool target = false) const;
  double action_max() const { return action_max_; }
  int64_t updates() const { return updates_; }
  ParamBuffer& actor_params() { return actor_params_; }
  ParamBuffer& critic_params() { return critic_params_; }
  void state(StateIo& io);
  // Multiply-adds per batch row of one update with an actor step (for FLOP accounting).
  int64_t macs_per_update_row() const;
  // Every GEMM on oneDNN (onednn_linear.h) instead of LibTorch's addmm: the same mathematics.
  void use_onednn(bool on);

 private:
  // Layer indices in its buffer (the same in critic_params_ and critic_target_params_): the
  // action joins the input of the first two.
  struct Critic {
    std::vector<int> layers;
  };
  torch::Tensor q(const ParamBuffer& params, const Critic& c, const torch::Tensor& obs,
                  const torch::Tensor& action) const;

  int obs_dim_, act_dim_;
  double action_max_;
  Td3Config config_;
  ParamBuffer actor_params_, critic_params_, actor_target_params_, critic_target_params_;
  Mlp actor_, actor_target_;
  Critic q1_, q2_;
  FlatAdam actor_adam_, critic_adam_;
  int64_t updates_ = 0;
};

}  // namespace lesson::rl
