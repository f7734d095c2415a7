// Small helpers between our seeded Rng, raw float arrays and tensors.
#pragma once

#include <torch/types.h>

#include <span>

#include "lesson/util/rng.h"

namespace lesson::rl {

// A tensor of standard normals drawn from rng (our stream, so runs are reproducible and the
// state is part of every checkpoint).
inline torch::Tensor normal_tensor(Rng& rng, std::initializer_list<int64_t> shape) {
  torch::Tensor t = torch::empty(shape, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (int64_t i = 0; i < t.numel(); ++i) p[i] = static_cast<float>(rng.normal());
  return t;
}

// A [1, n] tensor viewing (not copying) a float span; valid while the span is.
inline torch::Tensor row_view(std::span<const float> x) {
  return torch::from_blob(const_cast<float*>(x.data()), {1, static_cast<int64_t>(x.size())},
                          torch::kFloat32);
}

inline double mean_of(const torch::Tensor& t) { return t.mean().item<double>(); }

}  // namespace lesson::rl
