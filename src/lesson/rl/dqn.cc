#include "lesson/rl/dqn.h"


namespace lesson::rl {

Dqn::Dqn(int in_dim, int actions, const DqnConfig& config, Rng& init_rng)
    : actions_(actions), config_(config), adam_(params_, {.lr = config.lr}) {
  const std::vector<int> dims = mlp_dims(in_dim, config.hidden, actions);
  q_ = Mlp(params_, dims, Init::kTorchDefault);
  q_target_ = Mlp(target_params_, dims, Init::kTorchDefault);
  params_.finalize(init_rng);
  target_params_.finalize(init_rng);
  target_params_.copy_from(params_);
}

void Dqn::use_onednn(bool on) {
  params_.set_onednn(on);
  target_params_.set_onednn(on);
}

void Dqn::q_values(std::span<const float> x, std::vector<float>& out) const {
  const float* q = pass_.forward(q_, x.data(), 1);
  out.assign(q, q + actions_);
}

Dqn::Losses Dqn::update(const torch::Tensor& x, const torch::Tensor& action, const torch::Tensor& y) {
  const torch::Tensor q = q_.forward(x).gather(1, action).squeeze(1);
  const torch::Tensor loss =
      config_.loss == "huber" ? torch::huber_loss(q, y, at::Reduction::Mean, 1.0) : (q - y).pow(2).mean();
  params_.zero_grad();
  loss.backward();
  adam_.step();
  target_params_.soft_update_from(params_, 1.0 - config_.tau);
  return {loss.item<double>(), q.mean().item<double>()};
}

void Dqn::state(StateIo& io) {
  io.params("q", params_);
  io.target("q_target", target_params_, params_);
  io.adam("adam", adam_);
}

}  // namespace lesson::rl
