// Hand-written forward and backward passes of the ReLU MLPs over raw float arrays: no autograd,
// no tensors, no allocation after the first call at a given batch size. Every GEMM is oneDNN's
// sgemm (one thread); bias and ReLU are one fused pass after each GEMM, and the backward pass
// writes weight gradients straight into the ParamBuffer's flat gradient. The autograd path
// (Mlp::forward, onednn_linear) stays the definition: tests compare the two on the same inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "lesson/rl/mlp.h"

namespace lesson::rl {

// How a backward pass treats the network's parameter gradients.
enum class WeightGrads {
  kNone,        // input gradient only (the network is held fixed)
  kOverwrite,   // gradient = this pass's (no zero_grad needed)
  kAccumulate,  // gradient += this pass's
};

// Row-major C[m, n] = op(A) op(B) + beta * C on oneDNN, one thread.
void raw_sgemm(char ta, char tb, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda,
               const float* b, int64_t ldb, float beta, float* c, int64_t ldc);

// x[r] = [a[r], b[r] / b_div, c[r]] for n row-major rows of widths wa, wb, wc (b or c may be
// absent with width 0): the networks' input rows, e.g. the critic's [s, a / a_max, g].
void concat_rows(std::vector<float>& x, int n, const float* a, int wa, const float* b, int wb,
                 float b_div = 1.f, const float* c = nullptr, int wc = 0);

// h = max(x, 0), elementwise.
void relu(float* h, const float* x, int64_t count);
// g = (h > 0) ? g + g2 : 0: two gradients summed into a ReLU's output, taken back through it.
void add_relu_backward(float* g, const float* g2, const float* h, int64_t count);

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
