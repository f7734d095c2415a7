#include "lesson/baselines/nor_repr.h"

#include <c10/core/InferenceMode.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace lesson::baselines {

std::vector<double> nor_horizon_probs(int c, double gamma) {
  std::vector<double> p(c);
  double sum = 0;
  for (int k = 0; k < c; ++k) {
    p[k] = std::pow(gamma, k) / (k == c - 1 ? 1.0 - gamma : 1.0);
    sum += p[k];
  }
  for (double& v : p) v /= sum;
  return p;
}

torch::Tensor nor_distance(const torch::Tensor& x, const torch::Tensor& y, double tau, double kappa) {
  const torch::Tensor u = (x - y).abs();
  const torch::Tensor huber = torch::where(u <= kappa, 0.5 * u * u / kappa, u - 0.5 * kappa);
  return tau * huber.sum(-1);
}

NegativeMemory::NegativeMemory(int rows, int dim) : rows_(torch::zeros({rows, dim})) {}

void NegativeMemory::push(const torch::Tensor& z) {
  const torch::Tensor src = z.detach().to(torch::kFloat32).contiguous();
  const int64_t n = src.size(0), d = rows_.size(1), cap = rows_.size(0);
  if (src.size(1) != d) throw std::invalid_argument("NegativeMemory: row width mismatch");
  const float* in = src.data_ptr<float>();
  float* out = rows_.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    std::memcpy(out + (position_ % cap) * d, in + i * d, sizeof(float) * d);
    ++position_;
  }
}

void NegativeMemory::state(rl::StateIo& io) {
  io.floats("rows", rows_.data_ptr<float>(), static_cast<size_t>(rows_.numel()));
  io.counters("position", position_);
  io.check_range("position", "the memory's write count", position_, 0, int64_t{1} << 50);
}

torch::Tensor nor_log_partition(const torch::Tensor& p, const torch::Tensor& memory, double tau, double kappa) {
  // One pass over the [B, |M|] pairs without autograd (the loss holds the result fixed). With
  // tensor ops (a dozen [B, |M|, d] temporaries, kept for autograd) the whole update took 2.15 ms
  // at B = 100, |M| = 1024; with this loop 1.66 ms (Point Maze bench, beside two runs).
  const torch::Tensor pc = p.detach().to(torch::kFloat32).contiguous();
  const torch::Tensor mc = memory.detach().to(torch::kFloat32).contiguous();
  const int64_t b = pc.size(0), m = mc.size(0), d = pc.size(1);
  if (mc.size(1) != d) throw std::invalid_argument("nor_log_partition: row width mismatch");
  const float* pp = pc.data_ptr<float>();
  const float* mp = mc.data_ptr<float>();
  torch::Tensor out = torch::empty({b}, torch::kFloat32);
  float* op = out.data_ptr<float>();
  std::vector<double> scores(m);
  const double log_m = std::log(static_cast<double>(m));
  for (int64_t r = 0; r < b; ++r) {
    double top = -std::numeric_limits<double>::infinity();
    for (int64_t j = 0; j < m; ++j) {
      double dist = 0;
      for (int64_t i = 0; i < d; ++i) {
        const double u = std::abs(static_cast<double>(pp[r * d + i]) - mp[j * d + i]);
        dist += u <= kappa ? 0.5 * u * u / kappa : u - 0.5 * kappa;
      }
      scores[j] = -tau * dist;
      top = std::max(top, scores[j]);
    }
    double sum = 0;
    for (int64_t j = 0; j < m; ++j) sum += std::exp(scores[j] - top);
    op[r] = static_cast<float>(top + std::log(sum) - log_m);
  }
  return out;
}

NorLoss nor_loss(const torch::Tensor& p, const torch::Tensor& target, const torch::Tensor& memory,
                 double tau, double kappa) {
  NorLoss l;
  const int64_t b = p.size(0);
  l.log_z = nor_log_partition(p, memory, tau, kappa);
  l.close = nor_distance(p, target, tau, kappa).mean();
  const torch::Tensor shifted = nor_distance(p.narrow(0, 1, b - 1), target.narrow(0, 0, b - 1), tau, kappa);
  l.far = (-shifted - l.log_z.narrow(0, 1, b - 1)).exp().mean();
  l.total = l.close + l.far;
  return l;
}

NorRepresentation::NorRepresentation(int obs_dim, int act_dim, const NorReprConfig& config, Rng& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      act_dim_(act_dim),
      adam_(params_, {.lr = config.lr}),
      memory_(config.memory, config.dim) {
  if (config.batch < 2) throw std::invalid_argument("NOR's representation needs batches of 2 or more");
  using rl::Init;
  f_ = rl::Mlp(params_, rl::mlp_dims(obs_dim, config.f_hidden, config.dim), Init::kFanInUniform,
               Init::kSmallUniform);
  psi_ = rl::Mlp(params_, rl::mlp_dims(config.c * act_dim + obs_dim, config.psi_hidden, config.dim),
                 Init::kFanInUniform, Init::kSmallUniform);
  params_.finalize(init_rng);
  const std::vector<double> p = nor_horizon_probs(config.c, config.horizon_gamma);
  double run = 0;
  for (double v : p) cumulative_.push_back(run += v);
}

void NorRepresentation::encode(const float* obs, int n, float* out) const {
  c10::InferenceMode guard;
  const torch::Tensor x = torch::from_blob(const_cast<float*>(obs), {n, obs_dim_}, torch::kFloat32);
  const torch::Tensor z = f_.forward(x).contiguous();
  std::copy_n(z.data_ptr<float>(), static_cast<size_t>(n) * config_.dim, out);
}

torch::Tensor NorRepresentation::predict(const torch::Tensor& start, const torch::Tensor& flat_actions) const {
  return f_.forward(start) + psi_.forward(torch::cat({flat_actions, start}, 1));
}

torch::Tensor NorRepresentation::targets(const MetaBatch& batch, const std::vector<int>& k) const {
  const int n = batch.n, c = config_.c;
  torch::Tensor positive = torch::empty({n, obs_dim_});
  float* out = positive.data_ptr<float>();
  for (int b = 0; b < n; ++b) {
    const int h = std::min(k[b], batch.length[b] - 1);
    const float* row = h + 1 < batch.length[b]
                           ? batch.states.data() + (static_cast<size_t>(b) * c + h + 1) * obs_dim_
                           : batch.end.data() + static_cast<size_t>(b) * obs_dim_;
    std::copy_n(row, obs_dim_, out + static_cast<size_t>(b) * obs_dim_);
  }
  return f_.forward(positive);
}

NorRepresentation::Stats NorRepresentation::learn(const MetaBatch& batch, Rng& rng) {
  const int n = batch.n;
  std::vector<int> k(n);
  for (int& h : k) {
    const double u = rng.uniform(0, 1);
    h = static_cast<int>(std::upper_bound(cumulative_.begin(), cumulative_.end() - 1, u) - cumulative_.begin());
  }
  auto view = [n](const std::vector<float>& v, int64_t width) {
    return torch::from_blob(const_cast<float*>(v.data()), {n, width}, torch::kFloat32);
  };
  const torch::Tensor p = predict(view(batch.start, obs_dim_), view(batch.actions, int64_t{config_.c} * act_dim_));
  const torch::Tensor z = targets(batch, k);
  memory_.push(z);  // before use (baselines.md 3.2 step 4)
  const NorLoss l = nor_loss(p, z, memory_.rows(), config_.tau, config_.kappa);
  params_.zero_grad();
  l.total.backward();
  adam_.step();
  return {l.total.item<double>(), l.close.item<double>(), l.far.item<double>()};
}

void NorRepresentation::state(rl::StateIo& io) {
  io.params("params", params_);
  io.adam("adam", adam_);
  rl::StateIo memory = io.scope("memory");
  memory_.state(memory);
}

}  // namespace lesson::baselines
