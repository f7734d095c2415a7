// Small helpers between our seeded Rng, raw float arrays and tensors.
#pragma once

#include <torch/types.h>

#include <span>

#include "lesson/util/rng.h"

namespace lesson::rl {

// A tensor of standard normals drawn from rng (our stream, so runs are reproducible and the
// state is part of every checkpoint).
// Standard normals from rng, in order, into x.
inline void fill_normal(std::span<float> x, Rng& rng) {
  for (float& e : x) e = static_cast<float>(rng.normal());
}

inline torch::Tensor normal_tensor(Rng& rng, std::initializer_list<int64_t> shape) {
  torch::Tensor t = torch::empty(shape, torch::kFloat32);
  fill_normal({t.data_ptr<float>(), static_cast<size_t>(t.numel())}, rng);
  return t;
}

// A [1, n] tensor viewing (not copying) a float span; valid while the span is.
inline torch::Tensor row_view(std::span<const float> x) {
  return torch::from_blob(const_cast<float*>(x.data()), {1, static_cast<int64_t>(x.size())},
                          torch::kFloat32);
}

inline double mean_of(const torch::Tensor& t) { return t.mean().item<double>(); }

}  // namespace lesson::rl
