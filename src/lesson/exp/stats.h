// Across-seed summaries for curves: mean and a 95% confidence band from Student's t.
#pragma once

#include <cmath>
#include <vector>

namespace lesson::exp {

// Two-sided 97.5% quantile of Student's t with `dof` degrees of freedom (1.96 in the limit).
inline double t_quantile_975(int dof) {
  static const double table[] = {0,     12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365,
                                 2.306, 2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
                                 2.120, 2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069,
                                 2.064, 2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  if (dof < 1) return NAN;
  if (dof <= 30) return table[dof];
  return 1.96 + 2.4 / dof;  // close to the exact values past 30 (2.021 at 40, 2.000 at 60)
}

struct MeanBand {
  double mean = NAN, low = NAN, high = NAN;
  int n = 0;
};

// mean +- t * sd / sqrt(n); a single value gives a zero-width band.
inline MeanBand mean_band(const std::vector<double>& values) {
  MeanBand b;
  b.n = static_cast<int>(values.size());
  if (b.n == 0) return b;
  double sum = 0;
  for (double v : values) sum += v;
  b.mean = sum / b.n;
  if (b.n == 1) {
    b.low = b.high = b.mean;
    return b;
  }
  double sq = 0;
  for (double v : values) sq += (v - b.mean) * (v - b.mean);
  const double se = std::sqrt(sq / (b.n - 1)) / std::sqrt(static_cast<double>(b.n));
  const double half = t_quantile_975(b.n - 1) * se;
  b.low = b.mean - half;
  b.high = b.mean + half;
  return b;
}

}  // namespace lesson::exp
