#include "lesson/baselines/dco_eigenfunction.h"

#include <c10/core/InferenceMode.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "lesson/rl/adam.h"

namespace lesson::baselines {

EigenLoss eigen_loss_paper(const torch::Tensor& f, const torch::Tensor& f_next, const torch::Tensor& f_other,
                           double beta, double delta) {
  EigenLoss l;
  l.smoothness = 0.5 * (f - f_next).pow(2).mean();
  const torch::Tensor f2 = f.pow(2), other2 = f_other.pow(2);
  l.repulsion = beta * ((f2 - delta) * (other2 - delta) + f2 * other2).mean();
  l.total = l.smoothness + l.repulsion;
  return l;
}

EigenLoss eigen_loss_laplacian(const torch::Tensor& f, const torch::Tensor& f_next, const torch::Tensor& f_other,
                               double beta, double delta) {
  EigenLoss l;
  l.smoothness = 0.5 * (f - f_next).pow(2).mean();
  l.repulsion = beta * ((f.pow(2) - delta) * (f_other.pow(2) - delta) + 2.0 * f * f_other).mean();
  l.total = l.smoothness + l.repulsion;
  return l;
}

EigenLoss eigen_loss_code(const torch::Tensor& f, const torch::Tensor& y_in, double beta, double delta) {
  const torch::Tensor y = y_in.detach();  // the code feeds f(s') in as a constant (semi-gradient)
  EigenLoss l;
  l.smoothness = (f - y).pow(2).mean();
  l.repulsion = beta * (((f - delta) * (y - delta)).mean() + (f.pow(2) * y.pow(2)).mean() + (f - y).mean());
  l.total = l.smoothness + l.repulsion;
  return l;
}

double sorted_quantile(std::vector<float> values, double q) {
  if (values.empty()) throw std::invalid_argument("sorted_quantile: no values");
  const size_t n = values.size();
  const size_t i = std::min(n - 1, static_cast<size_t>(std::floor(q * static_cast<double>(n))));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  return values[i];
}

Eigenfunction::Eigenfunction(int obs_dim, const EigenConfig& config, Rng& init_rng)
    : config_(config), obs_dim_(obs_dim) {
  net_ = rl::Mlp(params_, rl::mlp_dims(obs_dim, config.hidden, 1), rl::Init::kTorchDefault);
  params_.finalize(init_rng);
}

void Eigenfunction::encode(const float* s, int n, float* out) const {
  c10::InferenceMode guard;
  const torch::Tensor z =
      net_.forward(torch::from_blob(const_cast<float*>(s), {n, obs_dim_}, torch::kFloat32)).contiguous();
  std::copy_n(z.data_ptr<float>(), n, out);
}

Eigenfunction::Stats Eigenfunction::train(const std::vector<float>& s, const std::vector<float>& next, Rng& rng) {
  const int64_t w = static_cast<int64_t>(s.size()) / obs_dim_;
  if (w < 1 || next.size() != s.size()) throw std::invalid_argument("Eigenfunction::train: no transitions");
  const torch::Tensor all = torch::from_blob(const_cast<float*>(s.data()), {w, obs_dim_}, torch::kFloat32);
  const torch::Tensor all_next = torch::from_blob(const_cast<float*>(next.data()), {w, obs_dim_}, torch::kFloat32);
  rl::FlatAdam adam(params_, {.lr = config_.lr});
  const bool code = config_.loss == "code";
  const int b = config_.batch;
  torch::Tensor picked = torch::empty({b}, torch::kInt64), other = torch::empty({b}, torch::kInt64);
  Stats stats;
  const int tail = std::max(1, config_.batches / 10);
  for (int step = 0; step < config_.batches; ++step) {
    int64_t* p = picked.data_ptr<int64_t>();
    for (int i = 0; i < b; ++i) p[i] = static_cast<int64_t>(rng.below(w));
    const torch::Tensor fs = net_.forward(all.index_select(0, picked));
    const torch::Tensor fn = net_.forward(all_next.index_select(0, picked));
    EigenLoss l;
    if (code) {
      l = eigen_loss_code(fs, fn, config_.beta, config_.delta);
    } else {
      int64_t* o = other.data_ptr<int64_t>();
      for (int i = 0; i < b; ++i) o[i] = static_cast<int64_t>(rng.below(w));
      const torch::Tensor fo = net_.forward(all.index_select(0, other));
      l = config_.loss == "paper" ? eigen_loss_paper(fs, fn, fo, config_.beta, config_.delta)
                                  : eigen_loss_laplacian(fs, fn, fo, config_.beta, config_.delta);
    }
    params_.zero_grad();
    l.total.backward();
    adam.step();
    if (step >= config_.batches - tail) {
      stats.loss += l.total.item<double>() / tail;
      stats.smoothness += l.smoothness.item<double>() / tail;
      stats.repulsion += l.repulsion.item<double>() / tail;
    }
  }
  return stats;
}

void Eigenfunction::set_thresholds(const std::vector<float>& states) {
  const int n = static_cast<int>(states.size() / obs_dim_);
  std::vector<float> f(n);
  encode(states.data(), n, f.data());
  lower_ = static_cast<float>(sorted_quantile(f, config_.lower_quantile));
  upper_ = static_cast<float>(sorted_quantile(f, config_.upper_quantile));
}

void Eigenfunction::state(rl::StateIo& io) {
  io.params("params", params_);
  std::vector<double> thresholds{lower_, upper_};
  io.doubles("thresholds", thresholds);
  if (io.loading()) {
    if (thresholds.size() != 2 || !std::isfinite(thresholds[0]) || !std::isfinite(thresholds[1]))
      throw rl::CorruptState("eigenfunction thresholds: not a finite lower and upper value");
    lower_ = static_cast<float>(thresholds[0]);
    upper_ = static_cast<float>(thresholds[1]);
  }
}

}  // namespace lesson::baselines
