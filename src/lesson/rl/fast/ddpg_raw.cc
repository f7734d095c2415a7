// The hand-written DDPG update over raw arrays (docs/speed.md): Ddpg::update_raw, the same
// update as Ddpg::update (ddpg.cc, the definition), with its actor and critic halves on two
// threads where a worker is given.
#include <cmath>

#include "lesson/rl/ddpg.h"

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

LowLosses Ddpg::update_raw(const RawLowBatch& b, concurrency::Worker* worker, bool soft_update) {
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

  concurrency::run_pair(worker, actor_step, critic_step);
  // After both steps: the critic step's target reads the actor target as it was before.
  if (soft_update)
    concurrency::run_pair(
        worker, [&] { actor_target_params_.soft_update_from(actor_params_, config_.polyak); },
        [&] { critic_target_params_.soft_update_from(critic_params_, config_.polyak); });
  return out;
}

}  // namespace lesson::rl
