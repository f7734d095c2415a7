// y = x W^T + b with all three GEMMs (forward, input gradient, weight gradient) on oneDNN's
// sgemm, as a LibTorch autograd function (docs/speed.md: ~2x OpenBLAS's AVX2 kernel at
// these shapes). Weight and bias gradients are accumulated straight into the ParamBuffer's
// flat gradient (beta = 1), so no gradient tensor is allocated or added afterwards.
#pragma once

#include <torch/types.h>

#include "lesson/rl/params.h"

namespace lesson::rl {

torch::Tensor onednn_linear(const torch::Tensor& x, const Linear& layer);

}  // namespace lesson::rl
