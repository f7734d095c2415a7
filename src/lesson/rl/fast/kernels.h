// The lowest kernels of the hand-written passes: oneDNN's sgemm on one thread, and the
// elementwise and row loops around it (bias, ReLU and their backward, column sums, input rows).
#pragma once

#include <cstdint>
#include <vector>

namespace lesson::rl {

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

// y[r, :] = max(y[r, :] + b, 0) (relu) or y[r, :] + b, for n rows of width out.
void add_bias(float* y, const float* b, int64_t n, int64_t out, bool relu);
// g *= (h > 0), the ReLU's backward, given its output h.
void relu_backward(float* g, const float* h, int64_t count);
// gb (=|+=) the column sums of g [n, out].
void column_sums(const float* g, int64_t n, int64_t out, float* gb, bool accumulate);

}  // namespace lesson::rl
