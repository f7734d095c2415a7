#include "lesson/subgoal/slowness.h"

#include <c10/core/InferenceMode.h>


namespace lesson::subgoal {

SlownessLoss slowness_loss(const torch::Tensor& a, const torch::Tensor& p, const torch::Tensor& n,
                           const std::string& variant, double margin) {
  SlownessLoss out;
  torch::Tensor near, far;
  if (variant == "paper") {
    // Eq. 2: ||phi(s_t) - phi(s_t+1)||_2 + max(0, m - ||phi(s_t) - phi(s_t+c)||_2).
    // (The small epsilon keeps the norm's gradient finite at zero.)
    near = ((a - p).pow(2).sum(1) + 1e-12).sqrt();
    far = ((a - n).pow(2).sum(1) + 1e-12).sqrt();
  } else {
    // Reference: squared differences averaged over the k dims, margin on that mean.
    near = (a - p).pow(2).mean(1);
    far = (a - n).pow(2).mean(1);
  }
  out.slowness = near;
  out.push = torch::clamp_min(margin - far, 0.0);
  out.hinge_active = (far < margin).to(torch::kFloat32);
  out.loss = (out.slowness + out.push).mean();
  return out;
}

Slowness::Slowness(int obs_dim, const SlownessConfig& config, Rng& init_rng)
    : config_(config), obs_dim_(obs_dim), adam_(params_, {.lr = config.lr}) {
  net_ = rl::Mlp(params_, rl::mlp_dims(obs_dim, config.hidden, config.dim), rl::Init::kTorchDefault);
  params_.finalize(init_rng);
}

void Slowness::encode(const float* obs, int n, float* out) const {
  if (raw_) {
    const float* y = encode_pass_.forward(net_, obs, n);
    std::copy_n(y, static_cast<size_t>(n) * config_.dim, out);
    return;
  }
  c10::InferenceMode guard;
  const torch::Tensor x =
      torch::from_blob(const_cast<float*>(obs), {n, obs_dim_}, torch::kFloat32);
  const torch::Tensor y = net_.forward(x).contiguous();
  std::copy_n(y.data_ptr<float>(), static_cast<size_t>(n) * config_.dim, out);
}

void Slowness::sample(const rl::EpisodeReplay& replay, Rng& rng) {
  replay.sample_triplets(config_.batch, config_.c, rng, triplets_);
}

UpdateStats Slowness::learn() {
  if (raw_) return learn_raw();
  const int64_t b = config_.batch;
  auto as_tensor = [&](std::vector<float>& v) {
    return torch::from_blob(v.data(), {b, obs_dim_}, torch::kFloat32);
  };
  // One forward over the stacked triplet, then the loss on its three slices.
  const torch::Tensor phi = net_.forward(
      torch::cat({as_tensor(triplets_.anchor), as_tensor(triplets_.positive),
                  as_tensor(triplets_.negative)},
                 0));
  const SlownessLoss l = slowness_loss(phi.narrow(0, 0, b), phi.narrow(0, b, b),
                                       phi.narrow(0, 2 * b, b), config_.loss, config_.margin);
  params_.zero_grad();
  l.loss.backward();
  adam_.step();
  UpdateStats s;
  s.loss = l.loss.item<double>();
  s.slowness = l.slowness.mean().item<double>();
  s.push = l.push.mean().item<double>();
  s.hinge_active = l.hinge_active.mean().item<double>();
  return s;
}

void Slowness::state(rl::StateIo& io) {
  io.params("params", params_);
  io.adam("adam", adam_);
}

void Slowness::load_transfer(rl::StateIo& io) { io.params("params", params_); }

}  // namespace lesson::subgoal
