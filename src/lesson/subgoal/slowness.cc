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

UpdateStats Slowness::learn() { return learn_on(triplets_, config_.batch, nullptr, nullptr, 0, 0.0); }

UpdateStats Slowness::learn_on(const rl::EpisodeReplay::TripletBatch& triplets, int n, const float* stable_obs,
                               const float* stable_target, int n_stable, double weight, float* per_triplet) {
  if (weight <= 0) n_stable = 0;
  if (raw_) return learn_raw(triplets, n, stable_obs, stable_target, n_stable, weight, per_triplet);
  const int64_t b = n;
  auto as_tensor = [&](const float* v, int64_t rows) {
    return torch::from_blob(const_cast<float*>(v), {rows, obs_dim_}, torch::kFloat32);
  };
  // One forward over the stacked triplet (and the stability states), then the loss on its slices.
  std::vector<torch::Tensor> blocks{as_tensor(triplets.anchor.data(), b), as_tensor(triplets.positive.data(), b),
                                    as_tensor(triplets.negative.data(), b)};
  if (n_stable > 0) blocks.push_back(as_tensor(stable_obs, n_stable));
  const torch::Tensor phi = net_.forward(torch::cat(blocks, 0));
  const SlownessLoss l = slowness_loss(phi.narrow(0, 0, b), phi.narrow(0, b, b),
                                       phi.narrow(0, 2 * b, b), config_.loss, config_.margin);
  torch::Tensor loss = l.loss, stable;
  if (n_stable > 0) {
    const torch::Tensor target =
        torch::from_blob(const_cast<float*>(stable_target), {n_stable, config_.dim}, torch::kFloat32);
    stable = (phi.narrow(0, 3 * b, n_stable) - target).pow(2).mean();
    loss = loss + weight * stable;
  }
  params_.zero_grad();
  loss.backward();
  adam_.step();
  if (per_triplet) {
    const torch::Tensor each = (l.slowness + l.push).detach().contiguous();
    std::copy_n(each.data_ptr<float>(), b, per_triplet);
  }
  UpdateStats s;
  s.loss = loss.item<double>();
  s.slowness = l.slowness.mean().item<double>();
  s.push = l.push.mean().item<double>();
  s.hinge_active = l.hinge_active.mean().item<double>();
  if (n_stable > 0) s.stable = stable.item<double>();
  return s;
}

void Slowness::state(rl::StateIo& io) {
  io.params("params", params_);
  io.adam("adam", adam_);
}

void Slowness::load_transfer(rl::StateIo& io) { io.params("params", params_); }

}  // namespace lesson::subgoal
