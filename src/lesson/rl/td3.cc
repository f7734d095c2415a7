#include "lesson/rl/td3.h"

#include <c10/core/InferenceMode.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "lesson/rl/fast/onednn_linear.h"
#include "lesson/rl/tensor_util.h"

namespace lesson::rl {

namespace {

Mlp make_actor(ParamBuffer& params, int obs_dim, int act_dim, const std::vector<int>& hidden) {
  return Mlp(params, mlp_dims(obs_dim, hidden, act_dim), Init::kFanInUniform, Init::kSmallUniform);
}

}  // namespace

Td3::Td3(int obs_dim, int act_dim, double action_max, const Td3Config& config, Rng& init_rng)
    : obs_dim_(obs_dim),
      act_dim_(act_dim),
      action_max_(action_max),
      config_(config),
      actor_adam_(actor_params_, {.lr = config.actor_lr}),
      critic_adam_(critic_params_, {.lr = config.critic_lr}) {
  if (config.hidden.size() < 2)
    throw std::invalid_argument(fmt::format("TD3's critics need two hidden layers or more (the action "
                                            "enters the first two); got {}", config.hidden.size()));
  if (config.policy_delay < 1) throw std::invalid_argument("TD3's policy_delay must be 1 or more");
  actor_ = make_actor(actor_params_, obs_dim, act_dim, config.hidden);
  actor_target_ = make_actor(actor_target_params_, obs_dim, act_dim, config.hidden);
  auto declare = [&](ParamBuffer& params, Critic& c) {
    const auto& h = config.hidden;
    c.layers.clear();
    c.layers.push_back(params.add_linear(obs_dim + act_dim, h[0], Init::kFanInUniform));
    c.layers.push_back(params.add_linear(h[0] + act_dim, h[1], Init::kFanInUniform));
    for (size_t i = 2; i < h.size(); ++i) c.layers.push_back(params.add_linear(h[i - 1], h[i], Init::kFanInUniform));
    c.layers.push_back(params.add_linear(h.back(), 1, Init::kSmallUniform));
  };
  declare(critic_params_, q1_);
  declare(critic_params_, q2_);
  Critic unused1, unused2;
  declare(critic_target_params_, unused1);
  declare(critic_target_params_, unused2);
  actor_params_.finalize(init_rng);
  critic_params_.finalize(init_rng);
  actor_target_params_.finalize(init_rng);
  critic_target_params_.finalize(init_rng);
  actor_target_params_.copy_from(actor_params_);
  critic_target_params_.copy_from(critic_params_);
}

torch::Tensor Td3::actor(const torch::Tensor& obs, bool target) const {
  return torch::tanh((target ? actor_target_ : actor_).forward(obs)) * action_max_;
}

torch::Tensor Td3::q(const ParamBuffer& params, const Critic& c, const torch::Tensor& obs,
                     const torch::Tensor& action) const {
  auto dense = [&](int layer, const torch::Tensor& x) {
    const Linear& l = params.linear(layer);
    return params.onednn() ? onednn_linear(x, l) : torch::addmm(l.bias, x, l.weight.t());
  };
  torch::Tensor h = torch::relu(dense(c.layers[0], torch::cat({obs, action}, 1)));
  h = torch::relu(dense(c.layers[1], torch::cat({h, action}, 1)));
  for (size_t i = 2; i + 1 < c.layers.size(); ++i) h = torch::relu(dense(c.layers[i], h));
  return dense(c.layers.back(), h);
}

std::pair<torch::Tensor, torch::Tensor> Td3::twin_q(const torch::Tensor& obs, const torch::Tensor& action,
                                                    bool target) const {
  const ParamBuffer& p = target ? critic_target_params_ : critic_params_;
  return {q(p, q1_, obs, action), q(p, q2_, obs, action)};
}

void Td3::use_onednn(bool on) {
  for (ParamBuffer* p : {&actor_params_, &critic_params_, &actor_target_params_, &critic_target_params_})
    p->set_onednn(on);
}

void Td3::act(std::span<const float> obs, std::span<float> action) const {
  c10::InferenceMode guard;
  const torch::Tensor a = actor(row_view(obs)).contiguous();
  std::copy_n(a.data_ptr<float>(), act_dim_, action.data());
}

Td3Losses Td3::update(const Td3Batch& b, Rng& rng) {
  const int64_t n = b.obs.size(0);
  Td3Losses out;
  torch::Tensor y;
  {
    at::NoGradGuard no_grad;
    const torch::Tensor noise = (normal_tensor(rng, {n, act_dim_}) * config_.target_noise)
                                    .clamp(-config_.target_noise_clip, config_.target_noise_clip);
    const torch::Tensor next_action = (actor(b.next_obs, /*target=*/true) + noise).clamp(-action_max_, action_max_);
    auto [q1, q2] = twin_q(b.next_obs, next_action, /*target=*/true);
    y = b.reward + config_.gamma * b.mask * torch::min(q1, q2);
  }
  auto [q1, q2] = twin_q(b.obs, b.action);
  auto huber = [&](const torch::Tensor& x) {
    return torch::huber_loss(x, y, at::Reduction::Mean, config_.huber_delta);
  };
  const torch::Tensor critic_loss = huber(q1) + huber(q2);
  critic_params_.zero_grad();
  critic_loss.backward();
  critic_adam_.step();
  out.critic = critic_loss.item<double>();
  out.q_mean = q1.mean().item<double>();
  out.actor = std::numeric_limits<double>::quiet_NaN();
  // The actor and targets on updates 0, d, 2d, ... (as TD3's `it % policy_freq == 0`), so that
  // the first update has an actor step.
  const bool actor_due = updates_ % config_.policy_delay == 0;
  ++updates_;
  if (actor_due) {
    critic_params_.set_requires_grad(false);
    const torch::Tensor actor_loss = -q(critic_params_, q1_, b.obs, actor(b.obs)).mean();
    actor_params_.zero_grad();
    actor_loss.backward();
    critic_params_.set_requires_grad(true);
    actor_adam_.step();
    out.actor = actor_loss.item<double>();
    out.actor_step = true;
    actor_target_params_.soft_update_from(actor_params_, 1.0 - config_.tau);
    critic_target_params_.soft_update_from(critic_params_, 1.0 - config_.tau);
  }
  return out;
}

void Td3::state(StateIo& io) {
  io.params("actor", actor_params_);
  io.params("critic", critic_params_);
  io.target("actor_target", actor_target_params_, actor_params_);
  io.target("critic_target", critic_target_params_, critic_params_);
  io.adam("actor_adam", actor_adam_);
  io.adam("critic_adam", critic_adam_);
  io.counters("updates", updates_);
  io.check_range("updates", "the update count", updates_, 0, int64_t{1} << 50);
}

int64_t Td3::macs_per_update_row() const {
  int64_t critic = 0;
  const auto& h = config_.hidden;
  critic += static_cast<int64_t>(obs_dim_ + act_dim_) * h[0] + static_cast<int64_t>(h[0] + act_dim_) * h[1];
  for (size_t i = 2; i < h.size(); ++i) critic += static_cast<int64_t>(h[i - 1]) * h[i];
  critic += h.back();
  // Target: actor + two critics forward; online: two critics forward and backward (x3); the
  // actor step: actor and Q1 forward and backward (x3, every policy_delay-th update).
  return actor_.macs() + 2 * critic + 3 * 2 * critic + 3 * (actor_.macs() + critic) / config_.policy_delay;
}

}  // namespace lesson::rl
