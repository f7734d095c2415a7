// Deep covering options' eigenfunction (Jinnai et al., ICLR 2020; baselines.md 4.2-4.3): a
// one-output network f(s) trained to approximate the second eigenfunction of the state graph's
// Laplacian (the Fiedler vector) from transitions, and the percentile thresholds that turn it
// into an option's termination set. The losses are free functions so that tests can pin them;
// Eigenfunction holds the network, trains it once and is frozen after.
#pragma once

#include <torch/types.h>

#include <string>
#include <vector>

#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::baselines {

struct EigenLoss {
  torch::Tensor total, smoothness, repulsion;  // total = smoothness + repulsion
};

// The paper form (baselines.md 4.2), f = f(s), f_next = f(s') over transitions and f_other = f(s~) over
// states drawn independently of them, all [B, 1]:
//   smoothness = 1/2 mean (f - f_next)^2
//   repulsion  = beta mean[(f^2 - delta)(f_other^2 - delta) + f^2 f_other^2]
EigenLoss eigen_loss_paper(const torch::Tensor& f, const torch::Tensor& f_next, const torch::Tensor& f_other,
                           double beta, double delta);
// The paper form has a constant minimiser: its repulsion depends on E f^2 alone, (E f^2 - delta)^2
// + (E f^2)^2, so f = +-sqrt(delta / 2) everywhere makes both terms minimal and nothing keeps f
// off the constant first eigenfunction (tests/dco_test.cc shows it collapsing). The default
// (dco.f_loss = laplacian) takes the cross terms j != k of Wu et al.'s repulsion (baselines.md 4.1) for
// F = (1, f), the constant first eigenfunction held fixed, 2 (1 f(s)) (1 f(s~)), in place of
// f(s)^2 f(s~)^2:
//   repulsion  = beta mean[(f^2 - delta)(f_other^2 - delta) + 2 f f_other]
// Its expectation (E f^2 - delta)^2 + 2 (E f)^2 asks for E f = 0, and E f^2 near delta: at
// finite beta, E f^2 = delta - lambda / (2 beta), with lambda the smoothness per unit variance,
// so f is the Fiedler vector, scaled, unless lambda > 2 beta delta = 0.2 (then f = 0). With
// delta = 0.05 this weighs the mean-zero term 1/delta times more than Wu's F = (sqrt(delta), f)
// would; it is ours, not Wu's exact objective.
EigenLoss eigen_loss_laplacian(const torch::Tensor& f, const torch::Tensor& f_next, const torch::Tensor& f_other,
                               double beta, double delta);
// The code form (baselines.md 4.2 [P≠C], Jinnai's SpectrumNetwork), with y = f(s') a constant (detached
// here, whatever the caller passes):
//   smoothness = mean (f - y)^2
//   repulsion  = beta [mean((f - delta)(y - delta)) + mean(f^2 y^2) + mean(f - y)]
EigenLoss eigen_loss_code(const torch::Tensor& f, const torch::Tensor& y, double beta, double delta);

// The q-quantile of values as the DCO code reads it off the sorted values: the one at index
// floor(q n), clipped to n - 1 (so a fraction floor(q n) / n of distinct values lies below it).
double sorted_quantile(std::vector<float> values, double q);

struct EigenConfig {
  std::vector<int> hidden{64, 64};
  std::string loss = "laplacian";  // laplacian, paper or code
  double lr = 1e-3;
  int batches = 1000, batch = 128;
  double beta = 2.0, delta = 0.05;
  double lower_quantile = 0.1, upper_quantile = 0.9;
};

class Eigenfunction {
 public:
  Eigenfunction(int obs_dim, const EigenConfig& config, Rng& init_rng);

  // f of row-major states [n, obs_dim] (autograd, for training and tests).
  torch::Tensor f(const torch::Tensor& s) const { return net_.forward(s); }
  // f of n row-major states, no autograd.
  void encode(const float* s, int n, float* out) const;
  // f of one state by the hand-written pass (no allocation once warm): the per-step
  // termination and applicability tests.
  float value(const float* s) const { return pass_.forward(net_, s, 1)[0]; }

  // Trains from scratch-initialised weights on transitions s -> s' (row-major [W, obs_dim] each):
  // config.batches Adam steps, each on config.batch transitions drawn with replacement from rng
  // and (laplacian and paper forms) as many independent states s~ drawn from the same s. Returns the mean
  // terms over the last tenth of the steps.
  struct Stats {
    double loss = 0, smoothness = 0, repulsion = 0;
  };
  Stats train(const std::vector<float>& s, const std::vector<float>& next, Rng& rng);
  // The termination (lower) and initiation (upper) thresholds from n row-major states.
  void set_thresholds(const std::vector<float>& states);
  float lower() const { return lower_; }
  float upper() const { return upper_; }
  // The termination set of the option: f(s) < lower.
  bool terminal(float f) const { return f < lower_; }

  rl::ParamBuffer& params() { return params_; }
  // The network and the thresholds (the Adam lives only while train() runs: f is frozen after).
  void state(rl::StateIo& io);

 private:
  EigenConfig config_;
  int obs_dim_;
  rl::ParamBuffer params_;
  rl::Mlp net_;
  mutable rl::MlpPass pass_;
  float lower_ = 0, upper_ = 0;
};

}  // namespace lesson::baselines
