// A deep Q-network over a discrete set of actions: Q(x, .) as one MLP with an output per action,
// its Polyak-averaged target copy and one Adam, updated towards targets the caller computes (so
// that an SMDP target over options, with masks of the actions allowed at each state, stays the
// caller's: DCO's policy over options, baselines/dco.h). Huber (delta 1) or squared loss on
// Q(x, a) of the taken actions.
#pragma once

#include <torch/types.h>

#include <span>
#include <string>
#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/fast/raw_mlp.h"
#include "lesson/rl/mlp.h"
#include "lesson/rl/params.h"
#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::rl {

struct DqnConfig {
  std::vector<int> hidden{256, 256};
  double lr = 1e-4;
  double tau = 0.005;           // target <- (1 - tau) target + tau online, after every update
  std::string loss = "huber";   // huber (delta 1) or mse
};

class Dqn {
 public:
  // The online network's initial weights, then the target's, from init_rng (the target is then
  // set to the online weights).
  Dqn(int in_dim, int actions, const DqnConfig& config, Rng& init_rng);

  int actions() const { return actions_; }
  // Q(x, .) of one row, without autograd.
  void q_values(std::span<const float> x, std::vector<float>& out) const;
  // Q(x, .) and Q_target(x, .) of rows x [n, in_dim] (autograd on the online one unless the
  // caller disables it).
  torch::Tensor q(const torch::Tensor& x) const { return q_.forward(x); }
  torch::Tensor q_target(const torch::Tensor& x) const { return q_target_.forward(x); }

  struct Losses {
    double loss = 0, q_mean = 0;  // the loss, and the mean Q(x, a) of the batch's actions
  };
  // One Adam step on the loss between Q(x, action) and y ([n], no gradient), then the soft
  // target update.
  Losses update(const torch::Tensor& x, const torch::Tensor& action, const torch::Tensor& y);

  int64_t macs() const { return q_.macs(); }  // one row's forward pass
  void use_onednn(bool on);
  // The online weights (q), the target (q_target) and Adam (adam).
  void state(StateIo& io);

 private:
  int actions_;
  DqnConfig config_;
  ParamBuffer params_, target_params_;
  Mlp q_, q_target_;
  FlatAdam adam_;
  mutable MlpPass pass_;
};

}  // namespace lesson::rl
