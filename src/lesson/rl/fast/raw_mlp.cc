#include "lesson/rl/fast/raw_mlp.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace lesson::rl {

const float* MlpPass::forward(const Mlp& net, const float* x, int n) {
  net_ = &net;
  x_ = x;
  n_ = n;
  const int depth = net.depth();
  acts_.resize(depth);
  const float* in = x;
  for (int i = 0; i < depth; ++i) {
    const Linear& l = net.layer(i);
    std::vector<float>& y = acts_[i];
    y.resize(static_cast<size_t>(n) * l.out);
    if (l.wt != nullptr)
      raw_sgemm('N', 'N', n, l.out, l.in, in, l.in, l.wt, l.out, 0.f, y.data(), l.out);
    else
      raw_sgemm('N', 'T', n, l.out, l.in, in, l.in, l.w, l.in, 0.f, y.data(), l.out);
    add_bias(y.data(), l.b, n, l.out, /*relu=*/i + 1 < depth);
    in = y.data();
  }
  return acts_.back().data();
}

void MlpPass::backward(const float* gy, WeightGrads mode, float* gx, int gx_begin, int gx_cols) {
  backward_inputs(gy, [&](int i) { if (mode != WeightGrads::kNone) weight_grads(i, mode); }, gx,
                  gx_begin, gx_cols);
}

void MlpPass::backward_inputs(const float* gy, const std::function<void(int)>& ready, float* gx,
                              int gx_begin, int gx_cols) {
  if (net_ == nullptr) throw std::logic_error("MlpPass::backward before forward");
  const int depth = net_->depth();
  const int n = n_;
  if (gx != nullptr) {
    const int in = net_->layer(0).in;
    if (gx_begin < 0 || gx_cols <= 0 || gx_begin + gx_cols > in)
      throw std::out_of_range("MlpPass::backward: input-gradient columns out of range");
  }
  grads_.resize(depth);
  // g: dL/d(pre-activation) of layer i; the output layer has no activation, so it is gy itself.
  g_out_ = gy;
  const float* g = gy;
  for (int i = depth - 1; i >= 0; --i) {
    const Linear& l = net_->layer(i);
    ready(i);
    if (i > 0) {
      std::vector<float>& next = grads_[i - 1];
      next.resize(static_cast<size_t>(n) * l.in);
      raw_sgemm('N', 'N', n, l.in, l.out, g, l.out, l.w, l.in, 0.f, next.data(), l.in);
      relu_backward(next.data(), acts_[i - 1].data(), static_cast<int64_t>(n) * l.in);
      g = next.data();
    } else if (gx != nullptr) {
      // gx = g W[:, begin:begin+cols]: only the input columns that are asked for.
      raw_sgemm('N', 'N', n, gx_cols, l.out, g, l.out, l.w + gx_begin, l.in, 0.f, gx, gx_cols);
    }
  }
}

void MlpPass::weight_grads(int i, WeightGrads mode) {
  if (mode == WeightGrads::kNone) return;
  const Linear& l = net_->layer(i);
  const int n = n_;
  const bool accumulate = mode == WeightGrads::kAccumulate;
  const float* g = i == net_->depth() - 1 ? g_out_ : grads_[i].data();
  const float* in = i == 0 ? x_ : acts_[i - 1].data();
  raw_sgemm('T', 'N', l.out, l.in, n, g, l.out, in, l.in, accumulate ? 1.f : 0.f, l.gw, l.in);
  column_sums(g, n, l.out, l.gb, accumulate);
}

}  // namespace lesson::rl
