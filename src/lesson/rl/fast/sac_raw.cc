// The hand-written SAC passes (docs/speed.md): the policy's forward and backward over raw
// arrays and Sac::update_raw, the same update as Sac::update (sac.cc, the definition), which
// the tests compare it with bit for bit where the GEMMs allow and to float tolerance otherwise.
#include <algorithm>
#include <cmath>

#include "lesson/rl/sac.h"
#include "lesson/rl/tensor_util.h"

namespace lesson::rl {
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
      // Gaussian log-density of u minus the tanh-and-scale Jacobian (Quirk A21), as sample().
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

SacLosses Sac::update_raw(const RawSacBatch& b, Rng& rng, concurrency::Worker* worker) {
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

  // The update as a graph of pieces (TaskGraph in concurrency/worker.h). kNext, kY, kRoute and the policy's
  // backward pass are this thread's; either thread may take the others, in its own order.
  //   kNext: a' ~ pi(x')          kPolicy: a~ ~ pi(x)      kC1/kC2: Q(x, a) forward
  //   kT1/kT2: Q_targ(x', a')     kY: the targets y        kB1/kB2: MSE(Q, y), Adam, soft update
  //   kP1/kP2: Q(x, a~), on the updated critic             kRoute: the policy loss and its split
  //   kG1/kG2: dL/da~ through each Q                       then the policy's backward and Adam
  concurrency::TaskGraph& g = s.tasks;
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

}  // namespace lesson::rl
