// The top-down view against worked examples (environments.md 7).
#include "lesson/envs/maze/top_down.h"

#include <gtest/gtest.h>

#include <vector>

#include "lesson/envs/maze/layout.h"
#include "test_util.h"

namespace lesson::envs::maze {
namespace {

std::vector<float> view_at(const Layout& l, double x, double y, std::vector<double> blocks = {},
                           bool fold = true) {
  std::vector<float> out(TopDownView::kValues);
  TopDownView(l, fold).compute(x, y, blocks, out.data());
  return out;
}

float at(const std::vector<float>& v, int row, int col, int channel) {
  return v[(row * 5 + col) * 3 + channel];
}

TEST(TopDownView, Maze1AtTheStart) {
  const auto v = view_at(Layout::named("maze1"), 0, 0);
  const int expected[5][5] = {
      {0, 0, 0, 0, 0}, {0, 1, 1, 1, 1}, {0, 1, 0, 0, 0}, {0, 1, 1, 1, 0}, {0, 1, 0, 0, 0}};
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 5; ++c) {
      EXPECT_FLOAT_EQ(at(v, r, c, 0), expected[r][c]) << r << "," << c;
      EXPECT_FLOAT_EQ(at(v, r, c, 1), 0.f);
      EXPECT_FLOAT_EQ(at(v, r, c, 2), 0.f);
    }
}

TEST(TopDownView, FractionalOverlapAtOneOne) {
  const auto v = view_at(Layout::named("maze1"), 1, 1);
  const float row1[5] = {0.25f, 0.9375f, 0.75f, 0.75f, 0.8125f};
  for (int c = 0; c < 5; ++c) EXPECT_NEAR(at(v, 1, c, 0), row1[c], 1e-6) << c;
}

TEST(TopDownView, FarWallsFoldIntoRowZero) {
  const Layout l = Layout::named("maze1");
  const auto folded = view_at(l, 8, 8);
  const float row0[5] = {3, 1, 1, 2, 0};  // Quirk E6
  for (int c = 0; c < 5; ++c) EXPECT_FLOAT_EQ(at(folded, 0, c, 0), row0[c]) << c;
  // Without the quirk, objects more than 2.5 cells away are simply not drawn.
  const auto plain = view_at(l, 8, 8, {}, false);
  for (int c = 0; c < 5; ++c) EXPECT_LE(at(plain, 0, c, 0), 1.f) << c;
}

TEST(TopDownView, BlocksAndChasmsThroughTheEnv) {
  EnvOptions o;
  o.maze.robot.reset_noise_scale = 0;
  {
    auto env = test::make_maze("ant-push-img", o);
    const auto& obs = env->reset(0).observation;
    ASSERT_EQ(obs.size(), 104u);
    const std::vector<float> view(obs.begin() + 29, obs.end());
    float channel2 = 0;
    for (int r = 0; r < 5; ++r)
      for (int c = 0; c < 5; ++c) channel2 += at(view, r, c, 2);
    EXPECT_FLOAT_EQ(at(view, 3, 2, 2), 1.f);  // the block at (0, 4)
    EXPECT_FLOAT_EQ(channel2, 1.f);
    EXPECT_EQ(obs[0], 0.f);  // x, y masked
    EXPECT_EQ(obs[1], 0.f);
  }
  {
    const auto v = view_at(Layout::named("fall"), 0, 0, {4, 4});
    EXPECT_FLOAT_EQ(at(v, 4, 2, 1), 1.f);
    EXPECT_FLOAT_EQ(at(v, 4, 3, 1), 1.f);
  }
}

}  // namespace
}  // namespace lesson::envs::maze
