// One network's parameters (or several networks trained by one optimizer) in one flat float
// buffer, with its gradient in a second flat buffer. Each weight and bias is a leaf tensor that
// views the buffer, so autograd works as usual while Adam, gradient clipping and target updates
// are single passes over contiguous memory (docs/speed.md: per-tensor optimizer chains
// dominate small-network updates in LibTorch).
#pragma once

#include <torch/types.h>

#include <vector>

#include "lesson/util/rng.h"

namespace lesson::rl {

enum class Init {
  kTorchDefault,  // nn.Linear's default: W, b ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in))
  kXavier,        // W ~ U(-sqrt(6/(fan_in+fan_out)), +...), b = 0
  // TensorFlow's variance_scaling(1/3, fan_in, uniform), as efficient-hrl's hidden layers (NOR):
  // W ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)), b = 0.
  kFanInUniform,
  kSmallUniform,  // efficient-hrl's output layers: W ~ U(-0.003, 0.003), b = 0
};

struct Linear {
  torch::Tensor weight;  // [out, in]
  torch::Tensor bias;    // [out]
  int in = 0, out = 0;
  // The same storage as raw pointers, for the hand-written passes (raw_mlp.h).
  float* w = nullptr;
  float* b = nullptr;
  float* gw = nullptr;
  float* gb = nullptr;
  // W^T [in, out] for narrow layers (out <= kNarrowOut), kept in step with the weights
  // (ParamBuffer::refresh_transposed): oneDNN's NT GEMM with few output columns is ~8x slower
  // than the NN GEMM on W^T (186 vs 22 us at 128x8x400). Null for wider layers, where keeping
  // W^T cost more than it saved (measured in lesson bench train).
  float* wt = nullptr;
  static constexpr int kNarrowOut = 16;
};

class ParamBuffer {
 public:
  ParamBuffer() = default;
  ParamBuffer(const ParamBuffer&) = delete;
  ParamBuffer& operator=(const ParamBuffer&) = delete;

  // Declares a linear layer; returns its index. All layers are declared before finalize().
  int add_linear(int in, int out, Init init);
  // Allocates the buffers and initialises every layer from rng.
  void finalize(Rng& rng);

  const Linear& linear(int i) const { return layers_[i]; }
  int num_layers() const { return static_cast<int>(layers_.size()); }
  int64_t numel() const { return numel_; }

  torch::Tensor& flat() { return flat_; }
  const torch::Tensor& flat() const { return flat_; }
  torch::Tensor& grad() { return grad_; }
  float* data() { return flat_.data_ptr<float>(); }
  const float* data() const { return flat_.data_ptr<float>(); }
  float* grad_data() { return grad_.data_ptr<float>(); }

  void zero_grad();
  // Recomputes the narrow layers' W^T from the weights. Done by finalize, copy_from,
  // soft_update_from, FlatAdam::step and load_params; whoever writes the weights another way
  // calls it before the next hand-written forward.
  void refresh_transposed() { refresh_transposed(0, numel_); }
  // The same for the layers whose weights start in [begin, end) (flat offsets).
  void refresh_transposed(int64_t begin, int64_t end);
  // Whether the Mlps over this buffer run their GEMMs on oneDNN (onednn_linear.h) instead of
  // LibTorch's addmm. Same mathematics; a speed switch.
  void set_onednn(bool on) { onednn_ = on; }
  bool onednn() const { return onednn_; }
  // Off while another network's loss backpropagates through this one, so autograd skips
  // weight gradients that would be thrown away.
  void set_requires_grad(bool on);
  // Scales the gradient so its global L2 norm is at most max_norm (as torch's clip_grad_norm_);
  // returns the norm before clipping.
  double clip_grad_norm(double max_norm);
  double grad_norm();
  // The factor clip_grad_norm applies for a gradient of this norm (1 when below max_norm), for
  // folding the clip into the optimizer's pass (FlatAdam::step).
  static float clip_scale(double norm, double max_norm);
  // this = src (same layout required).
  void copy_from(const ParamBuffer& src);
  // this = polyak * this + (1 - polyak) * src.
  void soft_update_from(const ParamBuffer& src, double polyak) {
    soft_update_from(src, polyak, 0, numel_);
  }
  // The same over the flat range [begin, end) only (one network of several in the buffer).
  void soft_update_from(const ParamBuffer& src, double polyak, int64_t begin, int64_t end);
  // True when both declare the same layer shapes in the same order.
  bool same_layout(const ParamBuffer& other) const;

 private:
  struct Decl {
    int in, out;
    Init init;
  };
  std::vector<Decl> decls_;
  std::vector<Linear> layers_;
  torch::Tensor flat_, grad_;
  std::vector<float> transposed_;
  int64_t numel_ = 0;
  bool onednn_ = false;
};

}  // namespace lesson::rl
