#include "lesson/rl/params.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "lesson/util/simd.h"

namespace lesson::rl {
namespace {

// Hot loops over whole buffers, compiled for AVX-512, AVX2+FMA and the baseline.
LESSON_CLONES_V4 double sum_of_squares(const float* g, int64_t n) {
  // 16 float lanes per block (a fixed order the compiler can vectorise), blocks summed in double.
  constexpr int kLanes = 16;
  constexpr int64_t kBlock = 4096;
  double total = 0.0;
  for (int64_t start = 0; start < n; start += kBlock) {
    const int64_t end = std::min(n, start + kBlock);
    float lane[kLanes] = {};
    int64_t i = start;
    for (; i + kLanes <= end; i += kLanes)
      for (int j = 0; j < kLanes; ++j) lane[j] += g[i + j] * g[i + j];
    for (; i < end; ++i) lane[0] += g[i] * g[i];
    for (int j = 0; j < kLanes; ++j) total += lane[j];
  }
  return total;
}

LESSON_CLONES void scale(float* g, int64_t n, float c) {
  for (int64_t i = 0; i < n; ++i) g[i] *= c;
}

LESSON_CLONES void blend(float* t, const float* s, int64_t n, float a, float b) {
  for (int64_t i = 0; i < n; ++i) t[i] = a * t[i] + b * s[i];
}

}  // namespace

int ParamBuffer::add_linear(int in, int out, Init init) {
  if (flat_.defined()) throw std::logic_error("ParamBuffer: add_linear after finalize");
  decls_.push_back({in, out, init});
  return static_cast<int>(decls_.size()) - 1;
}

void ParamBuffer::finalize(Rng& rng) {
  numel_ = 0;
  for (const auto& d : decls_) numel_ += static_cast<int64_t>(d.out) * d.in + d.out;
  flat_ = torch::empty({numel_}, torch::kFloat32);
  grad_ = torch::zeros({numel_}, torch::kFloat32);
  float* p = flat_.data_ptr<float>();
  int64_t offset = 0;
  for (const auto& d : decls_) {
    const int64_t nw = static_cast<int64_t>(d.out) * d.in;
    // Initialise in place: weights then biases, row-major, from our own seeded stream.
    if (d.init == Init::kTorchDefault) {
      const double bound = 1.0 / std::sqrt(static_cast<double>(d.in));
      for (int64_t i = 0; i < nw + d.out; ++i) p[offset + i] = static_cast<float>(rng.uniform(-bound, bound));
    } else {
      const double bound = d.init == Init::kXavier       ? std::sqrt(6.0 / (d.in + d.out))
                           : d.init == Init::kFanInUniform ? 1.0 / std::sqrt(static_cast<double>(d.in))
                                                           : 0.003;
      for (int64_t i = 0; i < nw; ++i) p[offset + i] = static_cast<float>(rng.uniform(-bound, bound));
      for (int64_t i = 0; i < d.out; ++i) p[offset + nw + i] = 0.f;
    }
    Linear l;
    l.in = d.in;
    l.out = d.out;
    // detach() shares storage: the leaf views the flat buffer. Its .grad views the flat
    // gradient, into which autograd accumulates in place.
    l.weight = flat_.narrow(0, offset, nw).view({d.out, d.in}).detach().requires_grad_(true);
    l.weight.mutable_grad() = grad_.narrow(0, offset, nw).view({d.out, d.in});
    l.bias = flat_.narrow(0, offset + nw, d.out).detach().requires_grad_(true);
    l.bias.mutable_grad() = grad_.narrow(0, offset + nw, d.out);
    l.w = p + offset;
    l.b = p + offset + nw;
    l.gw = grad_.data_ptr<float>() + offset;
    l.gb = l.gw + nw;
    layers_.push_back(l);
    offset += nw + d.out;
  }
  int64_t wt_numel = 0;
  for (const auto& d : decls_)
    if (d.out <= Linear::kNarrowOut) wt_numel += static_cast<int64_t>(d.out) * d.in;
  transposed_.assign(wt_numel, 0.f);
  int64_t wt_offset = 0;
  for (auto& l : layers_) {
    if (l.out > Linear::kNarrowOut) continue;
    l.wt = transposed_.data() + wt_offset;
    wt_offset += static_cast<int64_t>(l.out) * l.in;
  }
  refresh_transposed();
}

void ParamBuffer::refresh_transposed(int64_t begin, int64_t end) {
  constexpr int kTile = 16;  // blocked, so both sides stay in cache lines
  for (auto& l : layers_) {
    const int64_t offset = l.w - data();
    if (l.wt == nullptr || offset < begin || offset >= end) continue;
    for (int r0 = 0; r0 < l.out; r0 += kTile)
      for (int c0 = 0; c0 < l.in; c0 += kTile) {
        const int r1 = std::min(l.out, r0 + kTile), c1 = std::min(l.in, c0 + kTile);
        for (int r = r0; r < r1; ++r)
          for (int c = c0; c < c1; ++c)
            l.wt[static_cast<int64_t>(c) * l.out + r] = l.w[static_cast<int64_t>(r) * l.in + c];
      }
  }
}

void ParamBuffer::zero_grad() { grad_.zero_(); }

void ParamBuffer::set_requires_grad(bool on) {
  for (auto& l : layers_) {
    l.weight.requires_grad_(on);
    l.bias.requires_grad_(on);
  }
}

double ParamBuffer::clip_grad_norm(double max_norm) {
  const double norm = grad_norm();
  const float coef = clip_scale(norm, max_norm);
  if (coef < 1.f) scale(grad_data(), numel_, coef);
  return norm;
}

double ParamBuffer::grad_norm() { return std::sqrt(sum_of_squares(grad_data(), numel_)); }

float ParamBuffer::clip_scale(double norm, double max_norm) {
  const double coef = max_norm / (norm + 1e-6);
  return coef < 1.0 ? static_cast<float>(coef) : 1.f;
}

bool ParamBuffer::same_layout(const ParamBuffer& o) const {
  if (decls_.size() != o.decls_.size()) return false;
  for (size_t i = 0; i < decls_.size(); ++i)
    if (decls_[i].in != o.decls_[i].in || decls_[i].out != o.decls_[i].out) return false;
  return true;
}

void ParamBuffer::copy_from(const ParamBuffer& src) {
  if (!same_layout(src)) throw std::logic_error("ParamBuffer::copy_from: layouts differ");
  std::copy(src.data(), src.data() + numel_, data());
  refresh_transposed();
}

void ParamBuffer::soft_update_from(const ParamBuffer& src, double polyak, int64_t begin,
                                   int64_t end) {
  if (!same_layout(src)) throw std::logic_error("ParamBuffer::soft_update_from: layouts differ");
  blend(data() + begin, src.data() + begin, end - begin, static_cast<float>(polyak),
        static_cast<float>(1.0 - polyak));
  refresh_transposed(begin, end);
}

}  // namespace lesson::rl
