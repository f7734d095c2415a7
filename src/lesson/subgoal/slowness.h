// LESSON's learned subgoal space: phi trained with slowness + margin (algorithm.md 1.2, 2.7).
#pragma once

#include <torch/types.h>

#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/subgoal/space.h"

namespace lesson::subgoal {

struct SlownessConfig {
  std::vector<int> hidden{100, 100};  // reference: two hidden layers; paper: one
  int dim = 2;
  double lr = 1e-4;
  int batch = 100;
  int c = 20;  // the negative's offset: the high-level interval
  // reference: mean over dims of squared differences, hinge max(0, m - mean sq);
  // paper: Eq. 2 with L2 norms, hinge max(0, m - ||.||).
  std::string loss = "reference";
  double margin = 1.0;
};

// Per-sample terms and the batch loss, exposed for tests.
struct SlownessLoss {
  torch::Tensor loss, slowness, push, hinge_active;
};
SlownessLoss slowness_loss(const torch::Tensor& phi_anchor, const torch::Tensor& phi_positive,
                           const torch::Tensor& phi_negative, const std::string& variant,
                           double margin);

class Slowness final : public Space {
 public:
  Slowness(int obs_dim, const SlownessConfig& config, Rng& init_rng);
  std::string name() const override { return "lesson"; }
  int dim() const override { return config_.dim; }
  int batch() const { return config_.batch; }
  void encode(const float* obs, int n, float* out) const override;
  bool learnable() const override { return true; }
  void sample(const rl::EpisodeReplay& replay, Rng& rng) override;
  UpdateStats learn() override;
  // One Adam step on n triplets (rows of obs_dim each) plus, with weight > 0, HESS's stability
  // term weight * mean over states and dims of (phi(s) - target)^2 over n_stable states
  // (targets: n_stable x dim). Each triplet's own loss (slowness + push) goes to per_triplet
  // when given. learn() is this on the sampled batch without the term.
  UpdateStats learn_on(const rl::EpisodeReplay::TripletBatch& triplets, int n, const float* stable_obs,
                       const float* stable_target, int n_stable, double weight, float* per_triplet = nullptr);
  void state(rl::StateIo& io) override;
  void load_transfer(rl::StateIo& io) override;  // the weights; Adam starts fresh

  torch::Tensor forward(const torch::Tensor& obs) const { return net_.forward(obs); }
  rl::ParamBuffer& params() { return params_; }
  rl::FlatAdam& optimizer() { return adam_; }
  void use_onednn(bool on) { params_.set_onednn(on); }
  // Hand-written passes (raw_mlp.h) for encode and learn instead of LibTorch autograd.
  void use_raw(bool on) { raw_ = on; }
  int64_t macs_per_update() const override { return 3 * 3 * net_.macs() * config_.batch; }

 private:
  SlownessConfig config_;
  int obs_dim_;
  rl::ParamBuffer params_;
  rl::Mlp net_;
  rl::FlatAdam adam_;
  rl::EpisodeReplay::TripletBatch triplets_;
  UpdateStats learn_raw(const rl::EpisodeReplay::TripletBatch& triplets, int n, const float* stable_obs,
                        const float* stable_target, int n_stable, double weight, float* per_triplet);
  bool raw_ = false;
  rl::MlpPass pass_;
  mutable rl::MlpPass encode_pass_;
  std::vector<float> stacked_, g_phi_;
};

}  // namespace lesson::subgoal
