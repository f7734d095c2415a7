#include "lesson/rl/sac.h"

#include <ATen/core/grad_mode.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "lesson/rl/tensor_util.h"

namespace lesson::rl {
namespace {
const double kHalfLog2Pi = 0.5 * std::log(2.0 * M_PI);
}  // namespace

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
  // log(scale): Quirk 21).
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

void Sac::forward_policy(PolicyPass& p, const float* obs, int n, const float* eps) const {
  const int A = act_dim_;
  const float* pre = p.body.forward(body_, obs, n);
  const size_t hn = static_cast<size_t>(n) * body_.out_dim();
  p.h.resize(hn);
  relu(p.h.data(), pre, static_cast<int64_t>(hn));
  const float* mean = p.mean.forward(mean_head_, p.h.data(), n);
  const float* ls = p.log_std.forward(log_std_head_, p.h.data(), n);
  const size_t an = static_cast<size_t>(n) * A;
  p.log_std_clamped.resize(an);
  p.t.resize(an);
  p.action.resize(an);
  p.log_prob.assign(n, 0.f);
  const float scale = static_cast<float>(scale_);
  for (size_t i = 0; i < an; ++i) {
    p.log_std_clamped[i] = std::clamp(ls[i], -20.f, 2.f);
    const float u = eps ? mean[i] + std::exp(p.log_std_clamped[i]) * eps[i] : mean[i];
    p.t[i] = std::tanh(u);
    p.action[i] = p.t[i] * scale;
    if (eps) {
      // Gaussian log-density of u minus the tanh-and-scale Jacobian (Quirk 21), as sample().
      const float lp = (-0.5f * eps[i] * eps[i] - p.log_std_clamped[i] -
                        static_cast<float>(kHalfLog2Pi)) -
                       std::log(scale * (1.f - p.t[i] * p.t[i]) + 1e-6f);
      p.log_prob[i / A] += lp;
    }
  }
}

void Sac::backward_policy(PolicyPass& p, const float* eps, const float* g_action,
                          const float* g_log_prob, const std::function<void(int)>* body_ready) {
  const int A = act_dim_, n = p.body.rows();
  const size_t an = static_cast<size_t>(n) * A;
  const float scale = static_cast<float>(scale_);
  const float* ls_raw = p.log_std.output();
  std::vector<float>& g_mean = s_.g_mean;
  std::vector<float>& g_ls = s_.g_ls;
  g_mean.resize(an);
  g_ls.resize(an);
  for (size_t i = 0; i < an; ++i) {
    const float t = p.t[i], glp = g_log_prob[i / A];
    const float denom = scale * (1.f - t * t) + 1e-6f;
    // dL/dt: through the action and through the Jacobian term of log_prob.
    const float g_t = g_action[i] * scale + glp * (2.f * scale * t / denom);
    const float g_u = g_t * (1.f - t * t);
    g_mean[i] = g_u;
    // log_std: directly in log_prob (-1) and through u = mean + exp(log_std) * eps; the clamp
    // passes the gradient inside [-20, 2] only.
    const float g = -glp + g_u * std::exp(p.log_std_clamped[i]) * eps[i];
    g_ls[i] = (ls_raw[i] >= -20.f && ls_raw[i] <= 2.f) ? g : 0.f;
  }
  const int H = body_.out_dim();
  const size_t hn = static_cast<size_t>(n) * H;
  s_.g_h1.resize(hn);
  s_.g_h2.resize(hn);
  p.mean.backward(g_mean.data(), WeightGrads::kOverwrite, s_.g_h1.data(), 0, H);
  p.log_std.backward(g_ls.data(), WeightGrads::kOverwrite, s_.g_h2.data(), 0, H);
  add_relu_backward(s_.g_h1.data(), s_.g_h2.data(), p.h.data(), static_cast<int64_t>(hn));
  if (body_ready != nullptr)
    p.body.backward_inputs(s_.g_h1.data(), *body_ready);
  else
    p.body.backward(s_.g_h1.data(), WeightGrads::kOverwrite);
}

SacLosses Sac::update_raw(const RawSacBatch& b, Rng& rng, Worker* worker) {
  const int n = b.n, A = act_dim_, O = q1_.in_dim() - act_dim_;
  const size_t an = static_cast<size_t>(n) * A;
  const float alpha = static_cast<float>(config_.alpha), gamma = static_cast<float>(config_.gamma);
  const float lo = static_cast<float>(config_.target_low), hi = static_cast<float>(config_.target_high);
  const float inv_n = 1.f / static_cast<float>(n);
  Scratch& s = s_;
  SacLosses out;
  double l1_sq = 0, l2_sq = 0;
  const auto [q1_begin, q1_end] = q1_.param_range();
  const auto [q2_begin, q2_end] = q2_.param_range();
  if (q1_end != q2_begin || q2_end != critic_params_.numel())
    throw std::logic_error("Sac: the twin critics must fill the critic buffer in order");
  const int body_depth = body_.depth();
  const int body_in = kPieces, body_w = kPieces + body_depth;  // body pieces (see sac.h)
  s.tasks.reset(kPieces + 2 * body_depth);
  concat_rows(s.x_sa, n, b.obs, O, b.action, A);
  begin_critic_step();
  // Both noise draws first, in the definition's order (next action, then the policy's sample):
  // nothing else draws from rng in between.
  s.eps.resize(an);
  fill_normal(s.eps, rng);
  s.eps_pol.resize(an);
  fill_normal(s.eps_pol, rng);

  // The update as a graph of pieces (TaskGraph in worker.h). kNext, kY, kRoute and the policy's
  // backward pass are this thread's; either thread may take the others, in its own order.
  //   kNext: a' ~ pi(x')          kPolicy: a~ ~ pi(x)      kC1/kC2: Q(x, a) forward
  //   kT1/kT2: Q_targ(x', a')     kY: the targets y        kB1/kB2: MSE(Q, y), Adam, soft update
  //   kP1/kP2: Q(x, a~), on the updated critic             kRoute: the policy loss and its split
  //   kG1/kG2: dL/da~ through each Q                       then the policy's backward and Adam
  TaskGraph& g = s.tasks;
  auto piece = [&](int id) {
    switch (id) {
      case kPolicy:
        forward_policy(s.pol, b.obs, n, s.eps_pol.data());
        concat_rows(s.x_pol, n, b.obs, O, s.pol.action.data(), A);
        break;
      case kT1:
        g.wait(kNext);
        s.t1 = s.q1t.forward(q1_target_, s.x_next.data(), n);
        break;
      case kT2:
        g.wait(kNext);
        s.t2 = s.q2t.forward(q2_target_, s.x_next.data(), n);
        break;
      case kC1: s.q1_sa = s.q1.forward(q1_, s.x_sa.data(), n); break;
      case kC2: s.q2_sa = s.q2.forward(q2_, s.x_sa.data(), n); break;
      case kB1:
      case kB2: {
        const bool one = id == kB1;
        g.wait(one ? kC1 : kC2);
        g.wait(kY);
        const float* q = one ? s.q1_sa : s.q2_sa;
        std::vector<float>& gc = one ? s.gc1 : s.gc2;
        double& sq = one ? l1_sq : l2_sq;
        gc.resize(n);
        for (int i = 0; i < n; ++i) {
          const float d = q[i] - s.y[i];
          sq += static_cast<double>(d) * d;
          gc[i] = 2.f * d / static_cast<float>(n);
        }
        (one ? s.q1 : s.q2).backward(gc.data(), WeightGrads::kOverwrite);
        const int64_t begin = one ? q1_begin : q2_begin, end = one ? q1_end : q2_end;
        critic_step(one, begin, end);
        target_params_.soft_update_from(critic_params_, 1.0 - config_.tau, begin, end);
        break;
      }
      case kP1:
      case kP2:
        g.wait(kPolicy);
        g.wait(id == kP1 ? kB1 : kB2);
        if (id == kP1)
          s.p1 = s.q1p.forward(q1_, s.x_pol.data(), n);
        else
          s.p2 = s.q2p.forward(q2_, s.x_pol.data(), n);
        break;
      case kG1:
      case kG2: {
        const bool one = id == kG1;
        g.wait(kRoute);
        std::vector<float>& ga = one ? s.g_action : s.g_action2;
        ga.resize(an);
        (one ? s.q1p : s.q2p).backward((one ? s.gp1 : s.gp2).data(), WeightGrads::kNone, ga.data(),
                                       O, A);
        break;
      }
      default: throw std::logic_error("Sac: unknown piece");
    }
  };
  // Each thread's order is a topological order of the graph (so neither can wait on a piece
  // the other has yet to reach); the worker starts from the pieces that need nothing.
  // The policy body's weight gradients, once its backward pass has reached each layer.
  auto body_weights = [&](int id) {
    g.wait(body_in + (id - body_w));
    s.pol.body.weight_grads(id - body_w, WeightGrads::kOverwrite);
  };
  if (worker)
    worker->submit([&] {
      for (int id : {kC2, kC1, kPolicy, kT2, kT1, kB2, kB1, kP2, kP1, kG2, kG1}) g.take(id, piece);
      for (int i = body_depth - 1; i >= 0; --i) g.take(body_w + i, body_weights);
    });
  double loss = 0, q_sum = 0, lp_sum = 0;
  try {
    // y = clamp(r + mask * gamma * (min Q_targ(x', a') - alpha * log pi(a'|x')), lo, hi)
    g.run(kNext, [&](int) {
      forward_policy(s.next, b.next_obs, n, s.eps.data());
      concat_rows(s.x_next, n, b.next_obs, O, s.next.action.data(), A);
    });
    for (int id : {kPolicy, kT1, kT2}) g.take(id, piece);
    g.run(kY, [&](int) {
      g.wait(kT1);
      g.wait(kT2);
      s.y.resize(n);
      for (int i = 0; i < n; ++i) {
        const float soft_q = std::min(s.t1[i], s.t2[i]) - alpha * s.next.log_prob[i];
        s.y[i] = std::clamp(b.reward[i] + b.mask[i] * gamma * soft_q, lo, hi);
      }
    });
    // Critic: MSE(Q1, y) + MSE(Q2, y), one Adam step (each Q on its own range); then the
    // policy: mean(alpha * log pi(a~|x) - min Q(x, a~)) through the updated critic.
    for (int id : {kC1, kC2, kB1, kB2, kP1, kP2}) g.take(id, piece);
    g.run(kRoute, [&](int) {
      g.wait(kP1);
      g.wait(kP2);
      s.gp1.resize(n);
      s.gp2.resize(n);
      s.g_log_prob.resize(n);
      for (int i = 0; i < n; ++i) {
        const float p1 = s.p1[i], p2 = s.p2[i];
        const float q = std::min(p1, p2);
        loss += alpha * s.pol.log_prob[i] - q;
        q_sum += q;
        lp_sum += s.pol.log_prob[i];
        // min's gradient goes to the smaller one (half to each on a tie, as LibTorch's).
        const float gr = -inv_n;
        s.gp1[i] = p1 < p2 ? gr : (p1 == p2 ? 0.5f * gr : 0.f);
        s.gp2[i] = p2 < p1 ? gr : (p1 == p2 ? 0.5f * gr : 0.f);
        s.g_log_prob[i] = alpha * inv_n;
      }
    });
    for (int id : {kG1, kG2}) g.take(id, piece);
    g.wait(kG1);
    g.wait(kG2);
    for (size_t i = 0; i < an; ++i) s.g_action[i] += s.g_action2[i];
    const std::function<void(int)> body_ready = [&](int i) { g.run(body_in + i, [](int) {}); };
    backward_policy(s.pol, s.eps_pol.data(), s.g_action.data(), s.g_log_prob.data(), &body_ready);
    for (int i = 0; i < body_depth; ++i) g.take(body_w + i, body_weights);
    for (int i = 0; i < body_depth; ++i) g.wait(body_w + i);
    policy_adam_.step();
    if (worker) worker->wait();
  } catch (...) {
    g.abort();  // releases every wait, so the worker's job ends
    if (worker) {
      try {
        worker->wait();
      } catch (...) {
      }
    }
    if (g.error()) std::rethrow_exception(g.error());  // the cause, not an Aborted wait
    throw;
  }
  out.policy = loss / n;
  out.q_mean = q_sum / n;
  out.log_prob = lp_sum / n;
  out.critic = (l1_sq + l2_sq) / n;
  return out;
}

int64_t Sac::macs_per_update_row() const {
  // target: policy + 2 target Qs; critic fwd+bwd (x3) of 2 Qs; policy fwd+bwd (x3) + 2 Qs fwd+bwd input.
  const int64_t pol = body_.macs() + mean_head_.macs() + log_std_head_.macs();
  const int64_t q = q1_.macs();
  return (pol + 2 * q) + 3 * 2 * q + 3 * pol + 2 * 2 * q;
}

}  // namespace lesson::rl
