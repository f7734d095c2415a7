#include "lesson/util/rng.h"

#include <gtest/gtest.h>

#include <cmath>

namespace lesson {
namespace {

TEST(Rng, SameSeedSameStreamDifferentSeedDiffers) {
  Rng a(7), b(7), c(8);
  for (int i = 0; i < 100; ++i) {
    const uint64_t x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    if (i == 0) EXPECT_NE(x, c.next_u64());
  }
}

TEST(Rng, UniformAndNormalMoments) {
  Rng r(1);
  double sum = 0, sq = 0, nsum = 0, nsq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sq += u * u;
    const double z = r.normal();
    nsum += z;
    nsq += z * z;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
  EXPECT_NEAR(sq / n - 0.25, 1.0 / 12, 0.002);
  EXPECT_NEAR(nsum / n, 0.0, 0.01);
  EXPECT_NEAR(nsq / n, 1.0, 0.01);
}

TEST(Rng, BelowIsInRangeAndCoversIt) {
  Rng r(3);
  int counts[5] = {};
  for (int i = 0; i < 5000; ++i) {
    const auto k = r.below(5);
    ASSERT_LT(k, 5u);
    ++counts[k];
  }
  for (int c : counts) EXPECT_NEAR(c, 1000, 150);
}

TEST(Rng, StateRoundTripResumesTheStream) {
  Rng r(11);
  r.normal();  // leaves a spare normal in the state
  const auto saved = r.state();
  const double expected_normal = r.normal(), expected_uniform = r.uniform();
  Rng restored;
  restored.set_state(saved);
  EXPECT_EQ(restored.normal(), expected_normal);
  EXPECT_EQ(restored.uniform(), expected_uniform);
}

}  // namespace
}  // namespace lesson
