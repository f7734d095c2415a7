#include "lesson/rl/fast/onednn_linear.h"

#include <torch/csrc/autograd/custom_function.h>

#include <cstring>
#include <stdexcept>

#include "lesson/rl/fast/kernels.h"

namespace lesson::rl {
namespace {

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// y = x W^T + b for a contiguous x: bias rows first, then the GEMM accumulates onto them.
torch::Tensor affine(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b) {
  const int64_t n = x.size(0), in = w.size(1), out = w.size(0);
  torch::Tensor y = torch::empty({n, out}, x.options());
  float* yp = y.data_ptr<float>();
  const float* bp = b.data_ptr<float>();
  for (int64_t r = 0; r < n; ++r) std::memcpy(yp + r * out, bp, out * sizeof(float));
  raw_sgemm('N', 'T', n, out, in, x.data_ptr<float>(), in, w.data_ptr<float>(), in, 1.f, yp, out);
  return y;
}

struct OneDnnLinear : public torch::autograd::Function<OneDnnLinear> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x_in,
                               const torch::Tensor& w, const torch::Tensor& b) {
    const torch::Tensor x = x_in.contiguous();
    torch::Tensor y = affine(x, w, b);
    ctx->save_for_backward({x, w});
    // The gradient buffers of the leaves (views into the ParamBuffer's flat gradient).
    ctx->saved_data["gw"] = w.grad();
    ctx->saved_data["gb"] = b.grad();
    return y;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_out) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& x = saved[0];
    const torch::Tensor& w = saved[1];
    const torch::Tensor gy = grad_out[0].contiguous();
    const int64_t n = x.size(0), in = w.size(1), out = w.size(0);
    const float* gyp = gy.data_ptr<float>();
    torch::Tensor gx;
    if (ctx->needs_input_grad(0)) {
      gx = torch::empty({n, in}, gy.options());
      raw_sgemm('N', 'N', n, in, out, gyp, out, w.data_ptr<float>(), in, 0.f, gx.data_ptr<float>(), in);
    }
    if (ctx->needs_input_grad(1)) {
      torch::Tensor gw = ctx->saved_data["gw"].toTensor();
      raw_sgemm('T', 'N', out, in, n, gyp, out, x.data_ptr<float>(), in, 1.f, gw.data_ptr<float>(), in);
    }
    if (ctx->needs_input_grad(2)) {
      float* gb = ctx->saved_data["gb"].toTensor().data_ptr<float>();
      for (int64_t r = 0; r < n; ++r)
        for (int64_t j = 0; j < out; ++j) gb[j] += gyp[r * out + j];
    }
    // Weight and bias gradients were written in place: nothing for autograd to accumulate.
    return {gx, torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor onednn_linear(const torch::Tensor& x, const Linear& layer) {
  if (!layer.weight.grad().defined())
    throw std::logic_error("onednn_linear: the layer must come from a finalized ParamBuffer");
  // Without autograd (acting, targets) a plain forward is enough.
  if (!torch::GradMode::is_enabled() ||
      (!x.requires_grad() && !layer.weight.requires_grad()))
    return affine(x.contiguous(), layer.weight, layer.bias);
  return OneDnnLinear::apply(x, layer.weight, layer.bias);
}

}  // namespace lesson::rl
