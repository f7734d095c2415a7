// EMI (Kim et al., ICML 2019; baselines.md 5): state and action embeddings phi(s), psi(a) in
// R^d with linear dynamics phi(s') ~ phi(s) + psi(a) + e(s, a), trained with two Jensen-Shannon
// mutual-information bounds, a penalty on the error model e and a Gaussian prior on psi; its
// intrinsic reward rewards transitions the embedding predicts badly (or, as a variant, moving to
// less-visited regions of phi). Flat SAC adds it to the env reward (`--method emi`, baselines.md 5.4):
// the Bonus interface below is what FlatSac knows of it.
#pragma once

#include <torch/types.h>

#include <memory>
#include <string>
#include <vector>

#include "lesson/baselines/emi_config.h"
#include "lesson/util/memory_estimate.h"
#include "lesson/hrl/config.h"
#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/state.h"
#include "lesson/subgoal/space.h"

namespace lesson::baselines {

// An exploration bonus on a flat learner's reward: learn() once per env step, reshape() on each
// sampled update batch before the learner sees it.
class Bonus {
 public:
  virtual ~Bonus() = default;
  // One update of the bonus's own model on transitions from the replay.
  struct Stats {
    double loss = 0;
  };
  virtual Stats learn(const rl::TransitionReplay& replay, Rng& rng) = 0;
  // reward += the bonus of each of the batch's n transitions (states are the first obs_dim
  // columns of the stored x = s + G); returns the batch's mean bonus as added.
  virtual double reshape(rl::TransitionReplay::Batch& batch, int n, const rl::TransitionReplay& replay,
                         Rng& rng) = 0;
  virtual void state(rl::StateIo& io) = 0;
  // Env steps before learn() starts (the replay must hold a batch).
  virtual int batch() const = 0;
  // Its state representation, if it learns one.
  virtual const subgoal::Space* representation() const { return nullptr; }
};

// The terms of the EMI loss (baselines.md 5.1) for one batch, each a scalar tensor; total is the
// weighted sum. Inputs: phi(s), phi(s'), psi(a), e(s, a) as [B, d], and the two discriminators'
// outputs [B, 1] on joint and on marginal tuples.
struct EmiLoss {
  torch::Tensor total, residual, error, action_mi, obs_mi, kl;
};
struct EmiWeights {
  double error = 1e4, action_mi = 5e-2, obs_mi = 5e-2, kl = 0.1;
};
// The Jensen-Shannon MI loss: mean softplus(-T_joint) + mean softplus(T_marginal).
torch::Tensor jsd_mi_loss(const torch::Tensor& joint, const torch::Tensor& marginal);
// KL(N(mean, cov) || N(0, I)) of the batch's rows, with the sample covariance (unbiased,
// symmetrised) and its eigenvalues floored at 1e-6: (tr S + |mu|^2 - d - log det S) / 2.
torch::Tensor gaussian_prior_kl(const torch::Tensor& x);
EmiLoss emi_loss(const torch::Tensor& phi_s, const torch::Tensor& phi_next, const torch::Tensor& psi,
                 const torch::Tensor& err, const torch::Tensor& t_action_joint,
                 const torch::Tensor& t_action_marginal, const torch::Tensor& t_obs_joint,
                 const torch::Tensor& t_obs_marginal, const EmiWeights& w);
// The marginal partner of row b: the row half a batch away, (b + B/2) mod B.
torch::Tensor half_rotated(const torch::Tensor& x);

// Running mean and variance (Welford), for the bonus's scale.
struct RunningMoments {
  double count = 0, mean = 0, m2 = 0;
  void add(double x);
  double std() const;  // population std; 1 until two values were seen
};

class Emi final : public Bonus {
 public:
  // Its embedding, error and discriminator networks.
  static MemoryEstimate memory_estimate(const hrl::TrainConfig& config, const envs::EnvSpec& env);
  Emi(int obs_dim, int act_dim, double action_max, const EmiConfig& config, Rng& init_rng);

  Stats learn(const rl::TransitionReplay& replay, Rng& rng) override;
  double reshape(rl::TransitionReplay::Batch& batch, int n, const rl::TransitionReplay& replay,
                 Rng& rng) override;
  void state(rl::StateIo& io) override;
  int batch() const override { return config_.batch; }
  const subgoal::Space* representation() const override { return space_.get(); }

  // The embeddings of n transitions (row-major s [n, obs_dim], a [n, act_dim], s'), actions
  // clipped to the action box first.
  struct Embedded {
    torch::Tensor phi_s, phi_next, psi, err;
  };
  Embedded embed(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next) const;
  // The loss of one batch, discriminators included (the update minimises its total).
  EmiLoss loss(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next) const;
  // The raw intrinsic reward of each row, no gradient: the squared prediction residual, or
  // (emi.reward = diversity) kbar(phi(s)) - kbar(phi(s')) over `pool` states.
  torch::Tensor intrinsic(const torch::Tensor& s, const torch::Tensor& a, const torch::Tensor& next,
                          const torch::Tensor& pool) const;
  rl::ParamBuffer& params() { return params_; }
  const RunningMoments& moments() const { return moments_; }

 private:
  // The states (first obs_dim columns) of a stored x = s + G batch.
  torch::Tensor states(std::vector<float>& x, int n) const;

  EmiConfig config_;
  int obs_dim_, act_dim_, x_dim_ = 0;
  double action_max_;
  rl::ParamBuffer params_;
  rl::Mlp phi_, psi_, error_, t_action_, t_obs_;
  rl::FlatAdam adam_;
  RunningMoments moments_;
  rl::TransitionReplay::Batch scratch_, pool_;
  std::unique_ptr<subgoal::Space> space_;  // phi as a subgoal::Space, for `lesson slowness`
};

// EMI's bonus for a FlatSac (the method registry hands it to the `emi` entry's agent).
std::unique_ptr<Bonus> make_emi(const hrl::TrainConfig& config, int obs_dim, int act_dim, double action_max,
                                Rng& init_rng);

}  // namespace lesson::baselines
