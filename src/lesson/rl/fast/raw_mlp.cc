#include "lesson/rl/fast/raw_mlp.h"

#include <oneapi/dnnl/dnnl.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "lesson/util/simd.h"

namespace lesson::rl {
namespace {

// y[r, :] = max(y[r, :] + b, 0) (relu) or y[r, :] + b.
LESSON_CLONES void add_bias(float* y, const float* b, int64_t n, int64_t out, bool relu) {
  for (int64_t r = 0; r < n; ++r) {
    float* row = y + r * out;
    if (relu)
      for (int64_t j = 0; j < out; ++j) row[j] = std::max(row[j] + b[j], 0.f);
    else
      for (int64_t j = 0; j < out; ++j) row[j] += b[j];
  }
}

// g *= (h > 0), the ReLU's backward, given its output h.
LESSON_CLONES void relu_backward(float* g, const float* h, int64_t count) {
  for (int64_t i = 0; i < count; ++i) g[i] = h[i] > 0.f ? g[i] : 0.f;
}

LESSON_CLONES void relu_impl(float* h, const float* x, int64_t count) {
  for (int64_t i = 0; i < count; ++i) h[i] = std::max(x[i], 0.f);
}

LESSON_CLONES void add_relu_backward_impl(float* g, const float* g2, const float* h,
                                          int64_t count) {
  // The sum unconditionally, then the select: an add under the condition would not be
  // vectorised (GCC keeps possibly-trapping float ops where the source has them).
  for (int64_t i = 0; i < count; ++i) {
    const float sum = g[i] + g2[i];
    g[i] = h[i] > 0.f ? sum : 0.f;
  }
}

// gb (=|+=) column sums of g [n, out].
LESSON_CLONES void column_sums(const float* g, int64_t n, int64_t out, float* gb, bool accumulate) {
  if (!accumulate) std::fill(gb, gb + out, 0.f);
  for (int64_t r = 0; r < n; ++r) {
    const float* row = g + r * out;
    for (int64_t j = 0; j < out; ++j) gb[j] += row[j];
  }
}

}  // namespace

void relu(float* h, const float* x, int64_t count) { relu_impl(h, x, count); }

void add_relu_backward(float* g, const float* g2, const float* h, int64_t count) {
  add_relu_backward_impl(g, g2, h, count);
}

void raw_sgemm(char ta, char tb, int64_t m, int64_t n, int64_t k, const float* a, int64_t lda,
               const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  if (dnnl_sgemm(ta, tb, m, n, k, 1.f, a, lda, b, ldb, beta, c, ldc) != dnnl_success)
    throw std::runtime_error("dnnl_sgemm failed");
}

void concat_rows(std::vector<float>& x, int n, const float* a, int wa, const float* b, int wb,
                 float b_div, const float* c, int wc) {
  const int w = wa + wb + wc;
  x.resize(static_cast<size_t>(n) * w);
  for (int r = 0; r < n; ++r) {
    float* row = x.data() + static_cast<size_t>(r) * w;
    std::copy_n(a + static_cast<size_t>(r) * wa, wa, row);
    const float* br = b + static_cast<size_t>(r) * wb;
    if (b_div == 1.f)
      std::copy_n(br, wb, row + wa);
    else
      for (int j = 0; j < wb; ++j) row[wa + j] = br[j] / b_div;
    std::copy_n(c + static_cast<size_t>(r) * wc, wc, row + wa + wb);
  }
}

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
