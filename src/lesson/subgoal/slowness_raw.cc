// The slowness update by hand (docs/speed.md): Slowness::learn_raw, the same step as
// Slowness::learn (slowness.cc, the definition), without autograd or tensors.
#include <cmath>

#include "lesson/subgoal/slowness.h"

namespace lesson::subgoal {

// slowness_loss and its gradient by hand, on one pass over the stacked triplet.
// With n_stable > 0 the stability states follow the triplet in the stacked pass, and their rows
// of the output gradient carry weight * 2 (phi - target) / (n_stable k).
UpdateStats Slowness::learn_raw(const rl::EpisodeReplay::TripletBatch& triplets, int b, const float* stable_obs,
                                const float* stable_target, int n_stable, double weight, float* per_triplet) {
  const int k = config_.dim, d = obs_dim_;
  const size_t block = static_cast<size_t>(b) * d;
  stacked_.resize(3 * block + static_cast<size_t>(n_stable) * d);
  std::copy_n(triplets.anchor.data(), block, stacked_.data());
  std::copy_n(triplets.positive.data(), block, stacked_.data() + block);
  std::copy_n(triplets.negative.data(), block, stacked_.data() + 2 * block);
  if (n_stable > 0) std::copy_n(stable_obs, static_cast<size_t>(n_stable) * d, stacked_.data() + 3 * block);
  const float* phi = pass_.forward(net_, stacked_.data(), 3 * b + n_stable);
  g_phi_.assign(static_cast<size_t>(3 * b + n_stable) * k, 0.f);
  const bool paper = config_.loss == "paper";
  const float margin = static_cast<float>(config_.margin), inv_b = 1.f / static_cast<float>(b);
  double near_sum = 0, push_sum = 0, active = 0;
  for (int i = 0; i < b; ++i) {
    const float* a = phi + static_cast<size_t>(i) * k;
    const float* p = a + static_cast<size_t>(b) * k;
    const float* n = p + static_cast<size_t>(b) * k;
    float* ga = g_phi_.data() + static_cast<size_t>(i) * k;
    float* gp = ga + static_cast<size_t>(b) * k;
    float* gn = gp + static_cast<size_t>(b) * k;
    float sp = 0, sn = 0;
    for (int j = 0; j < k; ++j) {
      sp += (a[j] - p[j]) * (a[j] - p[j]);
      sn += (a[j] - n[j]) * (a[j] - n[j]);
    }
    // near, far and the derivative of each wrt its squared-difference sum.
    float near, far, d_near, d_far;
    if (paper) {
      near = std::sqrt(sp + 1e-12f);
      far = std::sqrt(sn + 1e-12f);
      d_near = 0.5f / near;
      d_far = 0.5f / far;
    } else {
      near = sp / static_cast<float>(k);
      far = sn / static_cast<float>(k);
      d_near = d_far = 1.f / static_cast<float>(k);
    }
    const float push = std::max(margin - far, 0.f);
    if (per_triplet) per_triplet[i] = near + push;
    near_sum += near;
    push_sum += push;
    active += far < margin ? 1 : 0;
    const bool push_grad = margin - far >= 0.f;  // clamp_min's gradient mask, as LibTorch's
    for (int j = 0; j < k; ++j) {
      const float g_near = 2.f * (a[j] - p[j]) * d_near * inv_b;
      const float g_far = push_grad ? -2.f * (a[j] - n[j]) * d_far * inv_b : 0.f;
      ga[j] = g_near + g_far;
      gp[j] = -g_near;
      gn[j] = -g_far;
    }
  }
  double stable_sum = 0;
  if (n_stable > 0) {
    const float* y = phi + static_cast<size_t>(3 * b) * k;
    float* g = g_phi_.data() + static_cast<size_t>(3 * b) * k;
    const size_t m = static_cast<size_t>(n_stable) * k;
    const float scale = static_cast<float>(2 * weight / static_cast<double>(m));
    for (size_t i = 0; i < m; ++i) {
      const float diff = y[i] - stable_target[i];
      stable_sum += double(diff) * diff;
      g[i] = scale * diff;
    }
    stable_sum /= static_cast<double>(m);
  }
  pass_.backward(g_phi_.data(), rl::WeightGrads::kOverwrite);
  adam_.step();
  UpdateStats s;
  s.slowness = near_sum / b;
  s.push = push_sum / b;
  s.stable = stable_sum;
  s.loss = s.slowness + s.push + weight * stable_sum;
  s.hinge_active = active / b;
  return s;
}

}  // namespace lesson::subgoal
