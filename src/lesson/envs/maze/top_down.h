// The "Images" variants' 5x5x3 top-down view (environments.md 7): computed from the maze
// grid, the movable blocks and the robot position, not rendered.
#pragma once

#include <array>
#include <span>
#include <vector>

namespace lesson::envs::maze {

class Layout;

class TopDownView {
 public:
  static constexpr int kSize = 5, kChannels = 3, kValues = kSize * kSize * kChannels;  // 75

  // fold: Quirk E6 (truncation toward zero for the index, floor for the fraction), as the
  // reference computes it; false uses floor for both.
  TopDownView(const Layout& layout, bool fold = true);

  // Writes the 75 values, row-major over (row, col, channel); rows follow +y, columns +x.
  // blocks_xy: current (x, y) of each movable block, in layout order.
  void compute(double robot_x, double robot_y, std::span<const double> blocks_xy,
               float* out) const;

 private:
  void splat(double ox, double oy, double rx, double ry, int channel, float* out) const;

  std::vector<std::array<double, 2>> walls_, chasms_;
  double scaling_;
  bool fold_;
};

}  // namespace lesson::envs::maze
