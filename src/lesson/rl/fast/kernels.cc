#include "lesson/rl/fast/kernels.h"

#include <oneapi/dnnl/dnnl.h>

#include <algorithm>
#include <stdexcept>

#include "lesson/util/simd.h"

namespace lesson::rl {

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

LESSON_CLONES void relu(float* h, const float* x, int64_t count) {
  for (int64_t i = 0; i < count; ++i) h[i] = std::max(x[i], 0.f);
}

LESSON_CLONES void add_relu_backward(float* g, const float* g2, const float* h, int64_t count) {
  // The sum unconditionally, then the select: an add under the condition would not be
  // vectorised (GCC keeps possibly-trapping float ops where the source has them).
  for (int64_t i = 0; i < count; ++i) {
    const float sum = g[i] + g2[i];
    g[i] = h[i] > 0.f ? sum : 0.f;
  }
}

// gb (=|+=) column sums of g [n, out].
LESSON_CLONES void column_sums(const float* g, int64_t n, int64_t out, float* gb,
                               bool accumulate) {
  if (!accumulate) std::fill(gb, gb + out, 0.f);
  for (int64_t r = 0; r < n; ++r) {
    const float* row = g + r * out;
    for (int64_t j = 0; j < out; ++j) gb[j] += row[j];
  }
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

}  // namespace lesson::rl
