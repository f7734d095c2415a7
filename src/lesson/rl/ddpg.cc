#include "lesson/rl/ddpg.h"

#include <ATen/core/grad_mode.h>
#include <c10/core/InferenceMode.h>

#include <cmath>

#include "lesson/rl/tensor_util.h"

namespace lesson::rl {
namespace {
// The distance transform and its derivative, in the float operation order of distance_to_q.
struct DistanceToQ {
  bool on;
  float log_gamma, one_minus_gamma;
  float q(float d) const { return on ? -(1.f - std::exp(d * log_gamma)) / one_minus_gamma : d; }
  // dL/dd from dL/dq.
  float grad(float d, float gq) const {
    return on ? gq / one_minus_gamma * std::exp(d * log_gamma) * log_gamma : gq;
  }
};
}  // namespace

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

LowLosses Ddpg::update_raw(const RawLowBatch& b, Worker* worker, bool soft_update) {
  const int n = b.n, O = obs_dim_, G = goal_dim_, A = act_dim_;
  const float a_max = static_cast<float>(action_max_);
  const float gamma = static_cast<float>(config_.gamma);
  const DistanceToQ dq{config_.distance_transform, static_cast<float>(std::log(config_.gamma)),
                       static_cast<float>(1.0 - config_.gamma)};
  Scratch& s = s_;
  s.critic_free.reset();
  s.next_half_ready.reset();
  LowLosses out;
  // The target actor's pass is split by rows between the two steps (it balances their work):
  // mu_targ(s', g) for rows [0, h) in the actor step, [h, n) in the critic step.
  const int h = n / 2;
  concat_rows(s.xa_t, n, b.next_obs, O, b.goal, G);
  s.next_action.resize(static_cast<size_t>(n) * A);
  auto target_actor_rows = [&](MlpPass& pass, int begin, int end) {
    if (end <= begin) return;
    const float* z = pass.forward(actor_target_, s.xa_t.data() + static_cast<size_t>(begin) * (O + G),
                                  end - begin);
    for (int i = 0; i < (end - begin) * A; ++i)
      s.next_action[static_cast<size_t>(begin) * A + i] = a_max * std::tanh(z[i]);
  };

  // Actor step: -mean Q(s, g, mu(s, g)) (+ action_l2 * mean (mu / a_max)^2), through the
  // critic as it is before its own step; the critic's weight gradients are not computed.
  auto actor_step = [&] {
    struct Release {  // the critic step must never wait forever, even if this step throws
      Scratch& s;
      ~Release() {
        s.next_half_ready.set();
        s.critic_free.set();
      }
    } release{s};
    target_actor_rows(s.actor_target, 0, h);
    s.next_half_ready.set();
    concat_rows(s.xa, n, b.obs, O, b.goal, G);
    const float* z = s.actor.forward(actor_, s.xa.data(), n);
    s.tanh_z.resize(static_cast<size_t>(n) * A);
    s.mu.resize(static_cast<size_t>(n) * A);
    for (int i = 0; i < n * A; ++i) {
      s.tanh_z[i] = std::tanh(z[i]);
      s.mu[i] = a_max * s.tanh_z[i];
    }
    concat_rows(s.xc_mu, n, b.obs, O, s.mu.data(), A, a_max, b.goal, G);
    const float* d = s.critic_mu.forward(critic_, s.xc_mu.data(), n);
    s.g_critic_mu.resize(n);
    double q_sum = 0;
    for (int i = 0; i < n; ++i) {
      q_sum += dq.q(d[i]);
      s.g_critic_mu[i] = dq.grad(d[i], -1.f / static_cast<float>(n));
    }
    double loss = -q_sum / n;
    // dL/d(mu / a_max): the critic's action columns only.
    s.g_z.resize(static_cast<size_t>(n) * A);
    s.critic_mu.backward(s.g_critic_mu.data(), WeightGrads::kNone, s.g_z.data(), O, A);
    s.critic_free.set();
    const float l2 = static_cast<float>(config_.action_l2);
    double l2_sum = 0;
    for (int i = 0; i < n * A; ++i) {
      float g = s.g_z[i] / a_max;  // dL/dmu
      if (l2 > 0) {
        const float m = s.mu[i] / a_max;
        l2_sum += static_cast<double>(m) * m;
        g += l2 * (2.f * m / static_cast<float>(n * A)) / a_max;
      }
      s.g_z[i] = g * a_max * (1.f - s.tanh_z[i] * s.tanh_z[i]);  // dL/dz
    }
    if (l2 > 0) loss += config_.action_l2 * l2_sum / (n * A);
    out.actor = loss;
    s.actor.backward(s.g_z.data(), WeightGrads::kOverwrite);
    actor_adam_.step(ParamBuffer::clip_scale(actor_params_.grad_norm(), config_.grad_clip));
  };

  // Critic step: y = r + gamma * Q_targ(s', g, mu_targ(s', g)) * not_done, then
  // mean (y - Q(s, g, a))^2; its Adam step waits until the actor step is done with the critic.
  auto critic_step = [&] {
    target_actor_rows(s.actor_target_hi, h, n);
    // Q(s, g, a) needs no target: it fills the time the other half of the target takes.
    concat_rows(s.xc, n, b.obs, O, b.action, A, a_max, b.goal, G);
    const float* d = s.critic.forward(critic_, s.xc.data(), n);
    s.next_half_ready.wait();
    concat_rows(s.xc_t, n, b.next_obs, O, s.next_action.data(), A, a_max, b.goal, G);
    const float* d_t = s.critic_target.forward(critic_target_, s.xc_t.data(), n);
    s.y.resize(n);
    for (int i = 0; i < n; ++i) s.y[i] = b.reward[i] + gamma * dq.q(d_t[i]) * b.not_done[i];

    s.g_critic.resize(n);
    double sq = 0, q_sum = 0;
    for (int i = 0; i < n; ++i) {
      const float q = dq.q(d[i]);
      const float diff = s.y[i] - q;
      sq += static_cast<double>(diff) * diff;
      q_sum += q;
      s.g_critic[i] = dq.grad(d[i], -2.f * diff / static_cast<float>(n));
    }
    out.critic = sq / n;
    out.q_mean = q_sum / n;
    s.critic.backward(s.g_critic.data(), WeightGrads::kOverwrite);
    const float clip = ParamBuffer::clip_scale(critic_params_.grad_norm(), config_.grad_clip);
    s.critic_free.wait();
    critic_adam_.step(clip);
  };

  run_pair(worker, actor_step, critic_step);
  // After both steps: the critic step's target reads the actor target as it was before.
  if (soft_update)
    run_pair(
        worker, [&] { actor_target_params_.soft_update_from(actor_params_, config_.polyak); },
        [&] { critic_target_params_.soft_update_from(critic_params_, config_.polyak); });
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
