#include "lesson/envs/maze/layout.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "test_util.h"

namespace lesson::envs::maze {
namespace {

TEST(Layout, BoundsAndHardGoalsMatchSpec) {
  struct Row {
    const char* name;
    double scaling, x_low, x_high, y_low, y_high;
    std::vector<double> goal;
  };
  for (const Row& r : {Row{"maze1", 4, -2, 10, -2, 10, {0, 8}},
                       Row{"push", 4, -6, 6, -2, 10, {0, 8}},
                       Row{"fall", 4, -2, 6, -2, 14, {0, 12, 2.5}},
                       Row{"fourrooms", 4, -6, 30, -6, 30, {28, 28}},
                       Row{"fourrooms", 2, -3, 15, -3, 15, {14, 14}}}) {
    const Layout l = Layout::named(r.name, r.scaling);
    EXPECT_EQ(l.x_low(), r.x_low) << r.name;
    EXPECT_EQ(l.x_high(), r.x_high) << r.name;
    EXPECT_EQ(l.y_low(), r.y_low) << r.name;
    EXPECT_EQ(l.y_high(), r.y_high) << r.name;
    EXPECT_EQ(l.hard_goal(), r.goal) << r.name;
  }
}

TEST(Layout, CellLookupIsHalfOpen) {
  const Layout l = Layout::named("maze1");
  // Cell (1, 1) centred at (0, 0) covers (-2, 2]; (1, 2) starts just past x = 2.
  EXPECT_EQ(l.lookup(2.0, 0.0).col, 1);
  EXPECT_EQ(l.lookup(2.0001, 0.0).col, 2);
  EXPECT_EQ(l.lookup(-1.9999, 0.0).col, 1);
  EXPECT_EQ(l.lookup(-2.0, 0.0).col, 0);
  // Interior walls (2, 1), (2, 2): x in (-2, 6], y in (2, 6].
  EXPECT_TRUE(l.in_wall(0.0, 4.0));
  EXPECT_TRUE(l.in_wall(6.0, 6.0));
  EXPECT_FALSE(l.in_wall(6.0001, 4.0));
  EXPECT_FALSE(l.in_wall(0.0, 2.0));
  EXPECT_FALSE(l.valid_goal(4.0, 4.0));
  EXPECT_TRUE(l.valid_goal(8.0, 4.0));
}

TEST(Layout, PushUsesClosedSquares) {
  const Layout l = Layout::named("push");
  // Wall (1, 3) is centred at (4, 0): its closed square includes the face x = 2 (E10).
  EXPECT_TRUE(l.in_wall(2.0, 0.0));
  EXPECT_FALSE(l.in_wall(1.999, 0.0));
  EXPECT_TRUE(l.valid_goal(0.0, 4.0));  // the movable block's cell is a valid goal
}

TEST(Layout, FallChasmsAreInvalidGoalsButNotWalls) {
  const Layout l = Layout::named("fall");
  EXPECT_TRUE(l.elevated());
  EXPECT_FALSE(l.in_wall(4.0, 8.0));
  EXPECT_FALSE(l.valid_goal(4.0, 8.0));
  EXPECT_FALSE(l.valid_goal(0.0, 8.0));
  EXPECT_TRUE(l.valid_goal(4.0, 12.0));
}

// 10k training goals per maze task: inside the goal box, never strictly inside a wall or chasm
// square (checked geometrically, independently of the lookup code), and every free cell reached.
TEST(TrainingGoals, NeverInAWallOrChasm) {
  for (const char* name : {"point-maze", "ant-maze", "ant-push", "ant-fall", "ant-fourrooms"}) {
    auto env = test::make_maze(name);
    const Layout& l = env->layout();
    const double half = 0.5 * l.scaling();
    std::map<std::pair<int, int>, int> hits;
    env->reset(42);
    for (int k = 0; k < 10000; ++k) {
      env->reset();
      const auto& g = env->goal();
      ASSERT_GE(g[0], l.x_low());
      ASSERT_LE(g[0], l.x_high());
      ASSERT_GE(g[1], l.y_low());
      ASSERT_LE(g[1], l.y_high());
      if (l.elevated()) {
        ASSERT_EQ(g.size(), 3u);
        ASSERT_EQ(g[2], 2.5);
      }
      for (int i = 0; i < l.rows(); ++i)
        for (int j = 0; j < l.cols(); ++j) {
          const Cell c = l.at(i, j);
          if (c != Cell::kWall && c != Cell::kChasm) continue;
          auto [cx, cy] = l.center(i, j);
          ASSERT_FALSE(std::abs(g[0] - cx) < half && std::abs(g[1] - cy) < half)
              << name << ": goal (" << g[0] << ", " << g[1] << ") in cell " << i << "," << j;
        }
      ++hits[{static_cast<int>(std::floor((g[1] + half) / l.scaling())),
              static_cast<int>(std::floor((g[0] + half) / l.scaling()))}];
    }
    int free_cells = 0;
    for (int i = 0; i < l.rows(); ++i)
      for (int j = 0; j < l.cols(); ++j) free_cells += l.at(i, j) != Cell::kWall && l.at(i, j) != Cell::kChasm;
    EXPECT_EQ(static_cast<int>(hits.size()), free_cells) << name;
  }
}

}  // namespace
}  // namespace lesson::envs::maze
