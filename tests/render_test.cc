#include "lesson/envs/maze/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "lesson/envs/registry.h"

namespace lesson::envs::maze {
namespace {

double mean(const std::vector<uint8_t>& v) {
  double s = 0;
  for (uint8_t x : v) s += x;
  return s / v.size();
}

// Pixels that differ by more than a little between two frames.
long changed(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  long n = 0;
  for (size_t i = 0; i < a.size(); ++i) n += std::abs(int(a[i]) - int(b[i])) > 16;
  return n;
}

TEST(Render, FramesHaveTheirSizeShowTheMazeAndFollowTheRobot) {
  auto env_owner = make_env("point-maze");
  auto& env = dynamic_cast<MazeEnv&>(*env_owner);
  env.reset(0);
  MazeRenderer renderer(env, 160, 120);
  std::vector<uint8_t> first, again, later, marked;
  renderer.render(env, {}, nullptr, "", first);
  ASSERT_EQ(first.size(), 160u * 120u * 3u);
  // Not blank: floor, walls and background differ a lot across the frame.
  double var = 0;
  const double m = mean(first);
  for (uint8_t x : first) var += (x - m) * (x - m);
  EXPECT_GT(std::sqrt(var / first.size()), 20.0);
  renderer.render(env, {}, nullptr, "", again);
  EXPECT_EQ(first, again);  // the same state draws the same picture
  const std::vector<float> forward{1.f, 0.f};  // the Point drives along +x from (0, 0)
  for (int t = 0; t < 40; ++t) env.step(forward);
  ASSERT_GT(env.obs().achieved_goal[0], 2.f);
  renderer.render(env, {}, nullptr, "", later);
  const long moved = changed(first, later);
  EXPECT_GT(moved, 20);      // the robot is drawn somewhere else
  EXPECT_LT(moved, 160 * 120 / 4);  // and the maze stays where it was
  // A marker and an inset are drawn on top.
  Inset inset{"phi", {{"path", {{0.f, 0.f}, {1.f, 1.f}}, {1, 1, 1, 1}}}, {-1, 2, -1, 2}};
  renderer.render(env, {{{8.0, 8.0, 0.5}, {0, 1, 0, 1}, 1.5}}, &inset, "caption", marked);
  EXPECT_GT(changed(later, marked), 100);
}

TEST(Render, RefusesAFrameTooSmall) {
  auto env = make_env("ant-maze");
  EXPECT_THROW(MazeRenderer(dynamic_cast<MazeEnv&>(*env), 10, 10), std::invalid_argument);
}

}  // namespace
}  // namespace lesson::envs::maze
