// Euclidean distances between small float vectors (goals, latents), summed in double.
#pragma once

#include <cmath>
#include <span>

namespace lesson {

// ||a - b||_2: each difference in float, squared and summed in double.
inline double l2_distance(std::span<const float> a, std::span<const float> b) {
  double sq = 0;
  for (size_t j = 0; j < a.size(); ++j) {
    const double d = a[j] - b[j];
    sq += d * d;
  }
  return std::sqrt(sq);
}

inline double l2_norm(std::span<const float> a) {
  double sq = 0;
  for (const float v : a) sq += static_cast<double>(v) * v;
  return std::sqrt(sq);
}

}  // namespace lesson
