#include "lesson/rl/mlp.h"

#include <stdexcept>

#include "lesson/rl/fast/onednn_linear.h"

namespace lesson::rl {

std::vector<int> mlp_dims(int in, const std::vector<int>& hidden, int out) {
  std::vector<int> d{in};
  d.insert(d.end(), hidden.begin(), hidden.end());
  if (out > 0) d.push_back(out);
  return d;
}

Mlp::Mlp(ParamBuffer& params, std::vector<int> dims, Init init) : Mlp(params, std::move(dims), init, init) {}

Mlp::Mlp(ParamBuffer& params, std::vector<int> dims, Init hidden, Init output)
    : params_(&params), dims_(std::move(dims)) {
  if (dims_.size() < 2) throw std::invalid_argument("Mlp needs at least input and output dims");
  for (size_t i = 0; i + 1 < dims_.size(); ++i)
    layers_.push_back(params.add_linear(dims_[i], dims_[i + 1], i + 2 == dims_.size() ? output : hidden));
}

torch::Tensor Mlp::trunk(const torch::Tensor& x) const {
  torch::Tensor h = x;
  for (size_t i = 0; i + 1 < layers_.size(); ++i) {
    const Linear& l = params_->linear(layers_[i]);
    h = torch::relu(params_->onednn() ? onednn_linear(h, l) : torch::addmm(l.bias, h, l.weight.t()));
  }
  return h;
}

torch::Tensor Mlp::head(const torch::Tensor& hidden) const {
  const Linear& l = params_->linear(layers_.back());
  return params_->onednn() ? onednn_linear(hidden, l) : torch::addmm(l.bias, hidden, l.weight.t());
}

torch::Tensor Mlp::forward(const torch::Tensor& x) const { return head(trunk(x)); }

std::pair<int64_t, int64_t> Mlp::param_range() const {
  const Linear& first = layer(0);
  const Linear& last = layer(depth() - 1);
  return {first.w - params_->data(), last.b + last.out - params_->data()};
}

int64_t Mlp::macs() const {
  int64_t n = 0;
  for (size_t i = 0; i + 1 < dims_.size(); ++i) n += static_cast<int64_t>(dims_[i]) * dims_[i + 1];
  return n;
}

}  // namespace lesson::rl
