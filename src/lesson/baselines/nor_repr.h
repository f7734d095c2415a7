// NOR's representation (Nachum et al., ICLR 2019, as efficient-hrl implements it; baselines.md
// 3.2-3.3): a subgoal space z = f(s) learned with an inverse goal model
// phi(s_t, a_t:t+c) = f(s_t) + Psi(a_t:t+c, s_t), trained so that phi predicts f(s_t+k+1) for a
// sampled horizon k, against a log-partition over a memory of recent targets. The pieces are
// free functions so that tests can pin them; NorRepresentation holds the networks and the
// memory and runs one update on a batch of meta-transitions.
#pragma once

#include <torch/types.h>

#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::baselines {

struct NorReprConfig {
  int dim = 2;  // subgoal dimension
  int c = 10;   // the meta period: actions per meta-transition
  std::vector<int> f_hidden{100, 100}, psi_hidden{400, 300};
  double lr = 1e-4;
  int batch = 100;
  double tau = 2.0, kappa = 0.1;  // D(x, y) = tau * sum_i huber_kappa(x_i - y_i)
  int memory = 1024;              // rows of the negative memory
  double horizon_gamma = 0.99;    // P(k) ~ gamma^k, the last horizon with the tail mass
};

// P(k) for k = 0..c-1: gamma^k for k < c - 1 and gamma^(c-1) / (1 - gamma) for k = c - 1,
// normalised (baselines.md 3.2 step 1: the code's form of the gamma^(k-1) w_k weights of Claim 4).
std::vector<double> nor_horizon_probs(int c, double gamma);

// D of every pair of rows: x [..., d] and y [..., d] broadcast against each other, summed over d.
torch::Tensor nor_distance(const torch::Tensor& x, const torch::Tensor& y, double tau, double kappa);

// The 1024 most recent targets z+, oldest overwritten first; zeros until filled.
class NegativeMemory {
 public:
  NegativeMemory(int rows, int dim);
  void push(const torch::Tensor& z);  // [B, dim], detached copies
  const torch::Tensor& rows() const { return rows_; }
  void state(rl::StateIo& io);

 private:
  torch::Tensor rows_;
  int64_t position_ = 0;
};

// log Z_b = logsumexp_j(-D(p_b, M_j)) - log |M| for every row of p [B, d] against the memory
// [|M|, d], without gradient (the loss holds it fixed): [B].
torch::Tensor nor_log_partition(const torch::Tensor& p, const torch::Tensor& memory, double tau, double kappa);

struct NorLoss {
  torch::Tensor total, close, far;
  torch::Tensor log_z;  // per sample, no gradient
};
// baselines.md 3.2 steps 5-8, with the memory already holding this batch's targets:
//   log Z_b = logsumexp_j(-D(p_b, M_j)) - log |M|
//   close   = mean_b D(p_b, z+_b)
//   far     = mean_{b >= 1} exp(-D(p_b, z+_{b-1}) - sg(log Z_b))   (the previous sample's target)
NorLoss nor_loss(const torch::Tensor& prediction, const torch::Tensor& target, const torch::Tensor& memory,
                 double tau, double kappa);

// Meta-transitions as the representation reads them: B rows of the start state, the c states
// s_t..s_t+c-1 and actions a_t..a_t+c-1 (row-major [B, c, .]; a period cut short by the
// episode's end has length < c, its missing actions zero), the end state s_t+len and the length.
struct MetaBatch {
  int n = 0;
  std::vector<float> start, states, actions, end;
  std::vector<int> length;
};

class NorRepresentation {
 public:
  NorRepresentation(int obs_dim, int act_dim, const NorReprConfig& config, Rng& init_rng);

  // z = f(s) of n row-major states.
  void encode(const float* obs, int n, float* out) const;
  torch::Tensor f(const torch::Tensor& obs) const { return f_.forward(obs); }
  // phi(s, A) = f(s) + Psi(flatten(A) + s).
  torch::Tensor predict(const torch::Tensor& start, const torch::Tensor& flat_actions) const;
  // The positive target of each row for horizons k (k clipped to the row's length - 1):
  // s_t+k+1, the end state when k + 1 reaches the length.
  torch::Tensor targets(const MetaBatch& batch, const std::vector<int>& k) const;
  // One Adam step on a batch: horizons drawn from rng, the batch's targets pushed to the memory
  // first, then nor_loss.
  struct Stats {
    double loss = 0, close = 0, far = 0;
  };
  Stats learn(const MetaBatch& batch, Rng& rng);

  rl::ParamBuffer& params() { return params_; }
  const NegativeMemory& memory() const { return memory_; }
  const NorReprConfig& config() const { return config_; }
  void state(rl::StateIo& io);

 private:
  NorReprConfig config_;
  int obs_dim_, act_dim_;
  rl::ParamBuffer params_;
  rl::Mlp f_, psi_;
  rl::FlatAdam adam_;
  NegativeMemory memory_;
  std::vector<double> cumulative_;  // of nor_horizon_probs
};

}  // namespace lesson::baselines
