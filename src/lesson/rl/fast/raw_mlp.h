// Hand-written forward and backward passes of the ReLU MLPs over raw float arrays: no autograd,
// no tensors, no allocation after the first call at a given batch size. Every GEMM is oneDNN's
// sgemm (one thread); bias and ReLU are one fused pass after each GEMM, and the backward pass
// writes weight gradients straight into the ParamBuffer's flat gradient. The autograd path
// (Mlp::forward, onednn_linear) stays the definition: tests compare the two on the same inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "lesson/rl/fast/kernels.h"
#include "lesson/rl/mlp.h"

namespace lesson::rl {

// How a backward pass treats the network's parameter gradients.
enum class WeightGrads {
  kNone,        // input gradient only (the network is held fixed)
  kOverwrite,   // gradient = this pass's (no zero_grad needed)
  kAccumulate,  // gradient += this pass's
};

// One forward pass of one Mlp, keeping what its backward pass needs. Not thread-safe; give each
// concurrent pass its own object.
class MlpPass {
 public:
  // y = net(x) for x [n, in] (row-major, kept by pointer until backward). Returns [n, out],
  // valid until the next forward on this object.
  const float* forward(const Mlp& net, const float* x, int n);
  const float* output() const { return acts_.back().data(); }
  int rows() const { return n_; }

  // From dL/dy [n, out]: the parameter gradients (per mode) and, where gx is not null, the
  // input-gradient columns [gx_begin, gx_begin + gx_cols) into gx [n, gx_cols].
  void backward(const float* gy, WeightGrads mode, float* gx = nullptr, int gx_begin = 0,
                int gx_cols = 0);
  // backward() in two halves that two threads may share: backward_inputs walks the
  // input-gradient chain from the output layer down, calling ready(i) as soon as layer i's
  // dL/d(pre-activation) is known; weight_grads(i) then gives layer i's parameter gradients
  // (any order, any thread, once ready(i) has been called). Together: backward(), bit for bit.
  void backward_inputs(const float* gy, const std::function<void(int)>& ready,
                       float* gx = nullptr, int gx_begin = 0, int gx_cols = 0);
  void weight_grads(int layer, WeightGrads mode);

 private:
  const Mlp* net_ = nullptr;
  const float* x_ = nullptr;
  int n_ = 0;
  std::vector<std::vector<float>> acts_;   // output of every layer (post-ReLU for hidden ones)
  std::vector<std::vector<float>> grads_;  // dL/d(pre-activation) of every hidden layer
  const float* g_out_ = nullptr;           // and of the output layer: gy, read in place
};

}  // namespace lesson::rl
