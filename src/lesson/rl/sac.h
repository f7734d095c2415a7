// Soft actor-critic with a tanh-squashed Gaussian policy and a twin Q critic, fixed entropy
// coefficient (algorithm.md 2.5). LESSON's high level, and the paper's Appendix-B low level.
#pragma once

#include <torch/types.h>

#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/params.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/concurrency/worker.h"

namespace lesson::rl {

class StateIo;

// log(2 pi) / 2: the Gaussian log-density's constant, in both the autograd and the raw update.
inline const double kHalfLog2Pi = 0.5 * std::log(2.0 * M_PI);

// A SAC acts in its own box (+-scale); where the env's bound differs (a unit-box SAC on the
// Ant's +-16), its actions go to the env times a factor, and stored env actions come back over
// it. to[i] = from[i] * factor; from and to may be the same span.
inline void scale_actions(std::span<const float> from, std::span<float> to, double factor) {
  for (size_t i = 0; i < from.size(); ++i) to[i] = static_cast<float>(from[i] * factor);
}

struct SacConfig {
  std::vector<int> hidden{256, 256};
  double lr = 3e-4;
  double gamma = 0.99;
  double tau = 0.005;
  double alpha = 0.2;
  // Target clamp (Quirk A8: the reference clamps to [-T, 0] when the env's reward is "sparse").
  double target_low = -std::numeric_limits<double>::infinity();
  double target_high = std::numeric_limits<double>::infinity();
  // Quirk A4, as the reference ran it (PyTorch 1.4): L1 and L2 each take their own step() of the
  // one critic Adam, so per update each Q network gets its real step and a zero-gradient
  // (momentum-only) step, and the step count rises by 2. false: one joint step on L1 + L2.
  bool separate_critic_steps = false;
};

struct SacBatch {
  torch::Tensor obs, action, reward, next_obs, mask;  // reward, mask: [B, 1]
};

// The same batch as raw row-major arrays of n rows (reward, mask: one value per row).
struct RawSacBatch {
  const float *obs, *action, *reward, *next_obs, *mask;
  int n;
};

struct SacLosses {
  double critic = 0, policy = 0, q_mean = 0, log_prob = 0;
};

class Sac {
 public:
  Sac(int obs_dim, int act_dim, double action_scale, const SacConfig& config, Rng& init_rng);

  // Batch-1 action without autograd: a stochastic draw, or tanh(mean) * scale.
  void act(std::span<const float> obs, std::span<float> action, bool deterministic, Rng& rng) const;

  // One update: twin-Q regression to the soft target, then the policy step, then the target
  // critic's soft update. The policy loss uses the critic after its step (Quirk A5); the Q losses
  // share one Adam step, or take one each (config.separate_critic_steps, Quirk A4).
  SacLosses update(const SacBatch& batch, Rng& rng);
  // The same update by hand-written passes (raw_mlp.h): the same draws from rng, the same
  // mathematics within float rounding. With a worker, Q2's share (its target pass, critic
  // step, Adam and target update on its range, and its passes in the policy step) runs there,
  // queued behind the worker's current job; the same bits with or without it.
  SacLosses update_raw(const RawSacBatch& batch, Rng& rng, concurrency::Worker* worker = nullptr);
  // One update on `batch` transitions drawn from replay into scratch: update_raw after
  // use_raw(true), update otherwise.
  SacLosses update_from(const TransitionReplay& replay, int batch, Rng& replay_rng, Rng& rng,
                        TransitionReplay::Batch& scratch, concurrency::Worker* worker = nullptr);
  // The same update on `batch` transitions already drawn into scratch (whose rewards a bonus
  // may have reshaped).
  SacLosses update_sampled(TransitionReplay::Batch& scratch, int batch, Rng& rng,
                           concurrency::Worker* worker = nullptr);
  // act() and update_from() by hand-written passes instead of LibTorch.
  void use_raw(bool on) { raw_ = on; }

  // Reparameterised sample: returns (action, log_prob [B, 1]); eps ~ N(0, 1) of shape [B, act].
  std::pair<torch::Tensor, torch::Tensor> sample(const torch::Tensor& obs,
                                                 const torch::Tensor& eps) const;
  torch::Tensor mean_action(const torch::Tensor& obs) const;
  // min(Q1, Q2) of the online (target = false) or target critic.
  torch::Tensor min_q(const torch::Tensor& obs, const torch::Tensor& action, bool target) const;
  std::pair<torch::Tensor, torch::Tensor> twin_q(const torch::Tensor& obs,
                                                 const torch::Tensor& action) const;

  ParamBuffer& policy_params() { return policy_params_; }
  ParamBuffer& critic_params() { return critic_params_; }
  ParamBuffer& target_params() { return target_params_; }
  FlatAdam& policy_optimizer() { return policy_adam_; }
  FlatAdam& critic_optimizer() { return critic_adam_; }
  // The networks and both Adams as checkpoint entries (rl/state.h), under the caller's scope.
  void state(StateIo& io);
  const SacConfig& config() const { return config_; }
  int64_t macs_per_update_row() const;
  void use_onednn(bool on) { policy_params_.set_onednn(on); critic_params_.set_onednn(on); target_params_.set_onednn(on); }

 private:
  std::pair<torch::Tensor, torch::Tensor> heads(const torch::Tensor& obs) const;
  // The critic's Adam step on one Q network's range (first: Q1), after begin_critic_step().
  void begin_critic_step();
  void critic_step(bool first, int64_t begin, int64_t end);

  SacConfig config_;
  int act_dim_;
  double scale_;
  ParamBuffer policy_params_, critic_params_, target_params_;
  Mlp body_, mean_head_, log_std_head_;
  Mlp q1_, q2_, q1_target_, q2_target_;
  FlatAdam policy_adam_, critic_adam_;

  // The policy's hand-written forward pass: mean, clamped log_std, and (given eps) the squashed
  // sample and its log-probability. Keeps what backward_policy needs.
  struct PolicyPass {
    MlpPass body, mean, log_std;
    std::vector<float> h, log_std_clamped, t, action, log_prob;
  };
  void forward_policy(PolicyPass& p, const float* obs, int n, const float* eps) const;
  // dL/d(action) [n, act] and dL/d(log_prob) [n] -> the policy's gradient (overwritten).
  // body_ready: where given, called as each body layer's gradient is known (MlpPass::
  // backward_inputs), and the body's weight gradients are left to the caller.
  void backward_policy(PolicyPass& p, const float* eps, const float* g_action,
                       const float* g_log_prob,
                       const std::function<void(int)>* body_ready = nullptr);
  bool raw_ = false;
  // The pieces of update_raw (see there).
  // Then, per policy-body layer i: kPieces + i, its gradient known (this thread's); kPieces +
  // depth + i, its weight gradients (either thread's).
  enum Piece { kNext, kPolicy, kT1, kT2, kY, kC1, kC2, kB1, kB2, kP1, kP2, kRoute, kG1, kG2, kPieces };
  struct Scratch {
    PolicyPass next, pol, act;
    MlpPass q1t, q2t, q1, q2, q1p, q2p;
    std::vector<float> eps, eps_pol, x_next, x_sa, x_pol, y, gc1, gc2, gp1, gp2, g_action,
        g_action2, g_log_prob, g_mean, g_ls, g_h1, g_h2;
    const float *t1 = nullptr, *t2 = nullptr, *q1_sa = nullptr, *q2_sa = nullptr, *p1 = nullptr,
                *p2 = nullptr;  // the Qs' outputs, in their passes
    concurrency::TaskGraph tasks;            // the update's pieces, shared with the worker
  };
  mutable Scratch s_;
};

}  // namespace lesson::rl
