// Adam over one ParamBuffer in a single fused pass (torch.optim.Adam's arithmetic, with coupled
// L2 weight decay as torch's `weight_decay`, not AdamW).
#pragma once

#include <vector>

#include "lesson/rl/params.h"

namespace lesson::rl {

struct AdamConfig {
  double lr = 1e-3;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  double weight_decay = 0.0;
};

class FlatAdam {
 public:
  // The moment buffers are sized on the first step, so the optimizer may be built before its
  // ParamBuffer is finalized.
  FlatAdam(ParamBuffer& params, AdamConfig config);

  // One step on grad_scale * gradient (a folded gradient-norm clip; the gradient buffer itself
  // is left as it is).
  void step(float grad_scale = 1.f);
  // The same step in parts, for two threads each updating one network of a shared buffer:
  // begin_step() once, then apply() over disjoint ranges that cover the buffer (each range's
  // W^T refreshed by its apply).
  //
  // begin_step(n) advances the step count by n at once, for n successive steps whose
  // sub-step i (0-based) apply(..., i) takes with step count (old count + i + 1).
  void begin_step(int sub_steps = 1);
  void apply(int64_t begin, int64_t end, float grad_scale = 1.f, int sub_step = 0);
  // All the sub-steps of begin_step(n) on one range, in order: the real gradient at sub-step
  // `real`, a zero gradient (a momentum-only step) at the others. This is what the reference's
  // twin critic gets from PyTorch <= 1.4, where zero_grad() zeroes rather than drops gradients
  // and two step() calls on one optimizer each move both Q networks (algorithm.md Quirk A4).
  void apply_one_of(int64_t begin, int64_t end, int real, float grad_scale = 1.f);
  void set_lr(double lr) { config_.lr = lr; }
  double lr() const { return config_.lr; }
  int64_t steps() const { return step_; }

  // State, for checkpoints.
  std::vector<float>& exp_avg() { ensure_state(); return m_; }
  std::vector<float>& exp_avg_sq() { ensure_state(); return v_; }
  void set_steps(int64_t s) { step_ = s; }

 private:
  void ensure_state();

  ParamBuffer* params_;
  AdamConfig config_;
  std::vector<float> m_, v_;
  int64_t step_ = 0;
  // The bias corrections of each sub-step of the last begin_step.
  static constexpr int kMaxSubSteps = 4;
  int sub_steps_ = 0;
  float step_size_[kMaxSubSteps] = {}, inv_sqrt_bc2_[kMaxSubSteps] = {};
};

}  // namespace lesson::rl
