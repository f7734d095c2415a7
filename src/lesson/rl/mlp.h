// A ReLU multilayer perceptron whose layers live in a ParamBuffer (possibly shared with other
// networks trained by the same optimizer, e.g. a twin critic).
#pragma once

#include <torch/types.h>

#include <vector>

#include "lesson/rl/params.h"

namespace lesson::rl {

// {in, hidden..., out}; out = 0 leaves the output layer off (a trunk whose last hidden layer
// is the output).
std::vector<int> mlp_dims(int in, const std::vector<int>& hidden, int out);

class Mlp {
 public:
  Mlp() = default;
  // dims = {input, hidden..., output}. Declares the layers; they exist once params is finalized.
  Mlp(ParamBuffer& params, std::vector<int> dims, Init init);
  // The same with the output layer initialised its own way (efficient-hrl: small uniform).
  Mlp(ParamBuffer& params, std::vector<int> dims, Init hidden, Init output);

  // ReLU after every layer but the last; no output activation.
  torch::Tensor forward(const torch::Tensor& x) const;
  // The hidden features (ReLU after every layer but the last), without the output layer.
  torch::Tensor trunk(const torch::Tensor& x) const;
  torch::Tensor head(const torch::Tensor& hidden) const;

  int in_dim() const { return dims_.front(); }
  int depth() const { return static_cast<int>(layers_.size()); }
  const Linear& layer(int i) const { return params_->linear(layers_[i]); }
  int out_dim() const { return dims_.back(); }
  // Where this network's parameters lie in its buffer's flat array: [first, second).
  std::pair<int64_t, int64_t> param_range() const;
  // Multiply-adds per input row (for FLOP accounting).
  int64_t macs() const;

 private:
  const ParamBuffer* params_ = nullptr;
  std::vector<int> dims_;
  std::vector<int> layers_;
};

}  // namespace lesson::rl
