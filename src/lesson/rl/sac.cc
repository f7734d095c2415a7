#include "lesson/rl/sac.h"

#include <ATen/core/grad_mode.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "lesson/rl/state.h"
#include "lesson/rl/tensor_util.h"

namespace lesson::rl {
Sac::Sac(int obs_dim, int act_dim, double action_scale, const SacConfig& config, Rng& init_rng)
    : config_(config),
      act_dim_(act_dim),
      scale_(action_scale),
      // Xavier-uniform weights and zero biases for every layer, as the reference's SAC.
      body_(policy_params_, mlp_dims(obs_dim, config.hidden, 0), Init::kXavier),
      mean_head_(policy_params_, {config.hidden.back(), act_dim}, Init::kXavier),
      log_std_head_(policy_params_, {config.hidden.back(), act_dim}, Init::kXavier),
      q1_(critic_params_, mlp_dims(obs_dim + act_dim, config.hidden, 1), Init::kXavier),
      q2_(critic_params_, mlp_dims(obs_dim + act_dim, config.hidden, 1), Init::kXavier),
      q1_target_(target_params_, mlp_dims(obs_dim + act_dim, config.hidden, 1), Init::kXavier),
      q2_target_(target_params_, mlp_dims(obs_dim + act_dim, config.hidden, 1), Init::kXavier),
      policy_adam_(policy_params_, {.lr = config.lr}),
      critic_adam_(critic_params_, {.lr = config.lr}) {
  policy_params_.finalize(init_rng);
  critic_params_.finalize(init_rng);
  target_params_.finalize(init_rng);
  target_params_.copy_from(critic_params_);
  target_params_.set_requires_grad(false);
}

std::pair<torch::Tensor, torch::Tensor> Sac::heads(const torch::Tensor& obs) const {
  const torch::Tensor h = torch::relu(body_.forward(obs));
  return {mean_head_.forward(h), torch::clamp(log_std_head_.forward(h), -20.0, 2.0)};
}

std::pair<torch::Tensor, torch::Tensor> Sac::sample(const torch::Tensor& obs,
                                                    const torch::Tensor& eps) const {
  auto [mean, log_std] = heads(obs);
  const torch::Tensor u = mean + log_std.exp() * eps;
  const torch::Tensor t = torch::tanh(u);
  // Gaussian log-density of u, minus the tanh-and-scale Jacobian (which includes
  // log(scale): Quirk A21).
  torch::Tensor log_prob = (-0.5 * eps.pow(2) - log_std - kHalfLog2Pi) -
                           torch::log(scale_ * (1 - t.pow(2)) + 1e-6);
  return {t * scale_, log_prob.sum(1, /*keepdim=*/true)};
}

torch::Tensor Sac::mean_action(const torch::Tensor& obs) const {
  return torch::tanh(heads(obs).first) * scale_;
}

std::pair<torch::Tensor, torch::Tensor> Sac::twin_q(const torch::Tensor& obs,
                                                    const torch::Tensor& action) const {
  const torch::Tensor x = torch::cat({obs, action}, 1);
  return {q1_.forward(x), q2_.forward(x)};
}

torch::Tensor Sac::min_q(const torch::Tensor& obs, const torch::Tensor& action,
                         bool target) const {
  const torch::Tensor x = torch::cat({obs, action}, 1);
  if (target) return torch::min(q1_target_.forward(x), q2_target_.forward(x));
  return torch::min(q1_.forward(x), q2_.forward(x));
}

void Sac::act(std::span<const float> obs, std::span<float> action, bool deterministic,
              Rng& rng) const {
  if (raw_) {
    PolicyPass& p = s_.act;
    s_.eps.resize(act_dim_);
    if (!deterministic) fill_normal(s_.eps, rng);
    forward_policy(p, obs.data(), 1, deterministic ? nullptr : s_.eps.data());
    std::copy_n(p.action.data(), act_dim_, action.begin());
    return;
  }
  c10::InferenceMode guard;
  const torch::Tensor x = row_view(obs);
  torch::Tensor a;
  if (deterministic) {
    a = mean_action(x);
  } else {
    a = sample(x, normal_tensor(rng, {1, act_dim_})).first;
  }
  const float* p = a.data_ptr<float>();
  std::copy(p, p + act_dim_, action.begin());
}

SacLosses Sac::update_from(const TransitionReplay& replay, int b, Rng& replay_rng, Rng& rng,
                           TransitionReplay::Batch& scratch, concurrency::Worker* worker) {
  replay.sample(b, replay_rng, scratch);
  return update_sampled(scratch, b, rng, worker);
}

SacLosses Sac::update_sampled(TransitionReplay::Batch& scratch, int b, Rng& rng, concurrency::Worker* worker) {
  if (raw_)
    return update_raw({scratch.obs.data(), scratch.action.data(), scratch.reward.data(),
                       scratch.next_obs.data(), scratch.mask.data(), b},
                      rng, worker);
  const int64_t in = static_cast<int64_t>(scratch.obs.size()) / b;
  auto t = [b](std::vector<float>& v, int64_t w) {
    return torch::from_blob(v.data(), {b, w}, torch::kFloat32);
  };
  return update({t(scratch.obs, in), t(scratch.action, act_dim_), t(scratch.reward, 1),
                 t(scratch.next_obs, in), t(scratch.mask, 1)},
                rng);
}

SacLosses Sac::update(const SacBatch& b, Rng& rng) {
  const int64_t n = b.obs.size(0);
  SacLosses out;
  // y = r + mask * gamma * (min Q_targ(x', a') - alpha * log pi(a'|x')),  a' ~ pi(x')
  torch::Tensor y;
  {
    at::NoGradGuard no_grad;
    auto [next_action, next_log_prob] = sample(b.next_obs, normal_tensor(rng, {n, act_dim_}));
    const torch::Tensor soft_q =
        min_q(b.next_obs, next_action, /*target=*/true) - config_.alpha * next_log_prob;
    y = (b.reward + b.mask * config_.gamma * soft_q).clamp(config_.target_low, config_.target_high);
  }
  // Critic: MSE(Q1, y) + MSE(Q2, y), one Adam step.
  critic_params_.zero_grad();
  auto [q1, q2] = twin_q(b.obs, b.action);
  const torch::Tensor critic_loss = (q1 - y).pow(2).mean() + (q2 - y).pow(2).mean();
  critic_loss.backward();  // each Q network's gradient is its own loss's
  begin_critic_step();
  const auto [q1_begin, q1_end] = q1_.param_range();
  const auto [q2_begin, q2_end] = q2_.param_range();
  critic_step(true, q1_begin, q1_end);
  critic_step(false, q2_begin, q2_end);

  // Policy: mean(alpha * log pi(a~|x) - min Q(x, a~)), with the updated critic held fixed.
  policy_params_.zero_grad();
  critic_params_.set_requires_grad(false);
  auto [action, log_prob] = sample(b.obs, normal_tensor(rng, {n, act_dim_}));
  const torch::Tensor q = min_q(b.obs, action, /*target=*/false);
  const torch::Tensor policy_loss = (config_.alpha * log_prob - q).mean();
  policy_loss.backward();
  critic_params_.set_requires_grad(true);
  policy_adam_.step();

  target_params_.soft_update_from(critic_params_, 1.0 - config_.tau);

  out.critic = critic_loss.item<double>();
  out.policy = policy_loss.item<double>();
  out.q_mean = q.mean().item<double>();
  out.log_prob = log_prob.mean().item<double>();
  return out;
}

void Sac::begin_critic_step() { critic_adam_.begin_step(config_.separate_critic_steps ? 2 : 1); }

void Sac::critic_step(bool first, int64_t begin, int64_t end) {
  // One joint step; or step() after L1, then after L2: Q1's real step first, Q2's second.
  critic_adam_.apply_one_of(begin, end, config_.separate_critic_steps && !first ? 1 : 0);
}

int64_t Sac::macs_per_update_row() const {
  // target: policy + 2 target Qs; critic fwd+bwd (x3) of 2 Qs; policy fwd+bwd (x3) + 2 Qs fwd+bwd input.
  const int64_t pol = body_.macs() + mean_head_.macs() + log_std_head_.macs();
  const int64_t q = q1_.macs();
  return (pol + 2 * q) + 3 * 2 * q + 3 * pol + 2 * 2 * q;
}

void Sac::state(StateIo& io) {
  io.params("policy", policy_params_);
  io.params("critic", critic_params_);
  io.target("critic_target", target_params_, critic_params_);
  io.adam("policy_adam", policy_adam_);
  io.adam("critic_adam", critic_adam_);
}

}  // namespace lesson::rl
