#include "lesson/rl/ddpg.h"

#include <ATen/core/grad_mode.h>
#include <c10/core/InferenceMode.h>

#include <cmath>

#include "lesson/rl/tensor_util.h"

namespace lesson::rl {

Ddpg::Ddpg(int obs_dim, int goal_dim, int act_dim, double action_max, const DdpgConfig& config,
           Rng& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      goal_dim_(goal_dim),
      act_dim_(act_dim),
      action_max_(action_max),
      actor_(actor_params_, mlp_dims(obs_dim + goal_dim, config.actor_hidden, act_dim),
             Init::kTorchDefault),
      critic_(critic_params_, mlp_dims(obs_dim + act_dim + goal_dim, config.critic_hidden, 1),
              Init::kTorchDefault),
      actor_target_(actor_target_params_, mlp_dims(obs_dim + goal_dim, config.actor_hidden, act_dim),
                    Init::kTorchDefault),
      critic_target_(critic_target_params_,
                     mlp_dims(obs_dim + act_dim + goal_dim, config.critic_hidden, 1),
                     Init::kTorchDefault),
      actor_adam_(actor_params_, {.lr = config.lr_actor}),
      critic_adam_(critic_params_,
                   {.lr = config.lr_critic, .weight_decay = config.critic_weight_decay}) {
  actor_params_.finalize(init_rng);
  critic_params_.finalize(init_rng);
  actor_target_params_.finalize(init_rng);
  critic_target_params_.finalize(init_rng);
  actor_target_params_.copy_from(actor_params_);
  critic_target_params_.copy_from(critic_params_);
  actor_target_params_.set_requires_grad(false);
  critic_target_params_.set_requires_grad(false);
}

torch::Tensor Ddpg::actor(const torch::Tensor& obs, const torch::Tensor& goal, bool target) const {
  const torch::Tensor x = torch::cat({obs, goal}, 1);
  return action_max_ * torch::tanh((target ? actor_target_ : actor_).forward(x));
}

torch::Tensor Ddpg::distance_to_q(const torch::Tensor& d) const {
  if (!config_.distance_transform) return d;
  const double g = config_.gamma;
  return -(1.0 - torch::exp(d * std::log(g))) / (1.0 - g);
}

torch::Tensor Ddpg::q(const torch::Tensor& obs, const torch::Tensor& goal,
                      const torch::Tensor& action, bool target) const {
  // Input order [s, a / a_max, g], as the reference's critic wrapper.
  const torch::Tensor x = torch::cat({obs, action / action_max_, goal}, 1);
  return distance_to_q((target ? critic_target_ : critic_).forward(x));
}

void Ddpg::act(std::span<const float> obs, std::span<const float> goal,
               std::span<float> action) const {
  if (raw_) {
    act_in_.assign(obs.begin(), obs.end());
    act_in_.insert(act_in_.end(), goal.begin(), goal.end());
    const float* z = act_pass_.forward(actor_, act_in_.data(), 1);
    const float a_max = static_cast<float>(action_max_);
    for (int i = 0; i < act_dim_; ++i) action[i] = a_max * std::tanh(z[i]);
    return;
  }
  c10::InferenceMode guard;
  const torch::Tensor a = actor(row_view(obs), row_view(goal), /*target=*/false);
  const float* p = a.data_ptr<float>();
  std::copy(p, p + act_dim_, action.begin());
}

LowLosses Ddpg::update(const LowBatch& b) {
  LowLosses out;
  // y = r + gamma * Q_targ(s', g, mu_targ(s', g)) * not_done   (no clipping: dense rewards)
  torch::Tensor y;
  {
    at::NoGradGuard no_grad;
    const torch::Tensor next_action = actor(b.next_obs, b.goal, /*target=*/true);
    y = b.reward + config_.gamma * q(b.next_obs, b.goal, next_action, /*target=*/true) * b.not_done;
  }
  // Actor: -mean Q(s, g, mu(s, g)) + action_l2 * mean (mu / a_max)^2. The reference also
  // computes critic weight gradients here and discards them; we skip them.
  actor_params_.zero_grad();
  critic_params_.set_requires_grad(false);
  const torch::Tensor mu = actor(b.obs, b.goal, /*target=*/false);
  torch::Tensor actor_loss = -q(b.obs, b.goal, mu, /*target=*/false).mean();
  if (config_.action_l2 > 0) actor_loss = actor_loss + config_.action_l2 * (mu / action_max_).pow(2).mean();
  actor_loss.backward();
  critic_params_.set_requires_grad(true);
  actor_params_.clip_grad_norm(config_.grad_clip);
  actor_adam_.step();

  // Critic: mean (y - Q(s, g, a))^2.
  critic_params_.zero_grad();
  const torch::Tensor q_sa = q(b.obs, b.goal, b.action, /*target=*/false);
  const torch::Tensor critic_loss = (y - q_sa).pow(2).mean();
  critic_loss.backward();
  critic_params_.clip_grad_norm(config_.grad_clip);
  critic_adam_.step();

  out.actor = actor_loss.item<double>();
  out.critic = critic_loss.item<double>();
  out.q_mean = q_sa.mean().item<double>();
  return out;
}

void Ddpg::soft_update_targets() {
  actor_target_params_.soft_update_from(actor_params_, config_.polyak);
  critic_target_params_.soft_update_from(critic_params_, config_.polyak);
}

void Ddpg::set_lr(double actor_lr, double critic_lr) {
  actor_adam_.set_lr(actor_lr);
  critic_adam_.set_lr(critic_lr);
}

int64_t Ddpg::macs_per_update_row() const {
  // target: actor + critic fwd; actor step: actor fwd+bwd (x3) + critic fwd + input grad (x2);
  // critic step: critic fwd+bwd (x3).
  return actor_.macs() + critic_.macs() + 3 * actor_.macs() + 2 * critic_.macs() +
         3 * critic_.macs();
}

}  // namespace lesson::rl
