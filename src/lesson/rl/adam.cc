#include "lesson/rl/adam.h"

#include <cmath>
#include <stdexcept>

#include "lesson/util/simd.h"

namespace lesson::rl {

FlatAdam::FlatAdam(ParamBuffer& params, AdamConfig config) : params_(&params), config_(config) {}

void FlatAdam::ensure_state() {
  if (static_cast<int64_t>(m_.size()) != params_->numel()) {
    m_.assign(params_->numel(), 0.f);
    v_.assign(params_->numel(), 0.f);
  }
}

namespace {
// The fused update over one contiguous buffer; compiled for AVX2+FMA and for the baseline,
// the loader picks the best the CPU has.
LESSON_CLONES_V4 void adam_pass(int64_t n, float* p, const float* g, float gs, float* m, float* v,
                                float b1, float b2, float wd, float step_size, float inv_sqrt_bc2,
                                float eps) {
  for (int64_t i = 0; i < n; ++i) {
    const float gi = g[i] * gs + wd * p[i];
    m[i] = b1 * m[i] + (1.f - b1) * gi;
    v[i] = b2 * v[i] + (1.f - b2) * gi * gi;
    p[i] -= step_size * m[i] / (__builtin_sqrtf(v[i]) * inv_sqrt_bc2 + eps);
  }
}
}  // namespace

void FlatAdam::begin_step(int sub_steps) {
  if (sub_steps < 1 || sub_steps > kMaxSubSteps)
    throw std::invalid_argument("FlatAdam::begin_step: sub_steps must be 1.." +
                                std::to_string(kMaxSubSteps));
  ensure_state();
  sub_steps_ = sub_steps;
  for (int i = 0; i < sub_steps; ++i) {
    ++step_;
    const double bc1 = 1.0 - std::pow(config_.beta1, step_);
    const double bc2 = 1.0 - std::pow(config_.beta2, step_);
    step_size_[i] = static_cast<float>(config_.lr / bc1);
    inv_sqrt_bc2_[i] = static_cast<float>(1.0 / std::sqrt(bc2));
  }
}

void FlatAdam::apply(int64_t begin, int64_t end, float grad_scale, int sub_step) {
  const float b1 = static_cast<float>(config_.beta1), b2 = static_cast<float>(config_.beta2);
  const float wd = static_cast<float>(config_.weight_decay);
  const float eps = static_cast<float>(config_.eps);
  adam_pass(end - begin, params_->data() + begin, params_->grad_data() + begin, grad_scale,
            m_.data() + begin, v_.data() + begin, b1, b2, wd, step_size_[sub_step],
            inv_sqrt_bc2_[sub_step], eps);
  params_->refresh_transposed(begin, end);
}

void FlatAdam::apply_one_of(int64_t begin, int64_t end, int real, float grad_scale) {
  // A zero gradient as grad_scale 0: the buffer's (finite) gradient times 0.
  for (int i = 0; i < sub_steps_; ++i) apply(begin, end, i == real ? grad_scale : 0.f, i);
}

void FlatAdam::step(float grad_scale) {
  begin_step();
  apply(0, params_->numel(), grad_scale);
}

}  // namespace lesson::rl
