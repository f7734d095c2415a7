#include "lesson/envs/maze/top_down.h"

#include <algorithm>
#include <cmath>

#include "lesson/envs/maze/layout.h"

namespace lesson::envs::maze {

TopDownView::TopDownView(const Layout& layout, bool fold)
    : scaling_(layout.scaling()), fold_(fold) {
  for (int i = 0; i < layout.rows(); ++i)
    for (int j = 0; j < layout.cols(); ++j) {
      auto [cx, cy] = layout.center(i, j);
      if (layout.at(i, j) == Cell::kWall) walls_.push_back({cx, cy});
      if (layout.at(i, j) == Cell::kChasm) chasms_.push_back({cx, cy});
    }
}

void TopDownView::compute(double robot_x, double robot_y, std::span<const double> blocks_xy,
                          float* out) const {
  std::fill(out, out + kValues, 0.f);
  for (const auto& w : walls_) splat(w[0], w[1], robot_x, robot_y, 0, out);
  for (const auto& c : chasms_) splat(c[0], c[1], robot_x, robot_y, 1, out);
  for (size_t b = 0; b + 1 < blocks_xy.size(); b += 2)
    splat(blocks_xy[b], blocks_xy[b + 1], robot_x, robot_y, 2, out);
}

// Adds a one-cell square centred at (ox, oy) to the view by area overlap.
void TopDownView::splat(double ox, double oy, double rx, double ry, int channel,
                        float* out) const {
  const double s = scaling_;
  const double row_pos = 2 + (oy - ry + s / 2) / s;
  const double col_pos = 2 + (ox - rx + s / 2) / s;
  // Quirk E6: the index truncates toward zero while the fraction is floor-based.
  const int row = fold_ ? static_cast<int>(row_pos) : static_cast<int>(std::floor(row_pos));
  const int col = fold_ ? static_cast<int>(col_pos) : static_cast<int>(std::floor(col_pos));
  const double fr = row_pos - std::floor(row_pos);
  const double fc = col_pos - std::floor(col_pos);
  auto weights = [](double f) {
    return std::array<double, 3>{std::max(0.0, 0.5 - f),
                                 std::min(1.0, f + 0.5) - std::max(0.0, f - 0.5),
                                 std::max(0.0, f - 0.5)};
  };
  const auto wr = weights(fr), wc = weights(fc);
  for (int dr = -1; dr <= 1; ++dr) {
    const int r = row + dr;
    if (r < 0 || r >= kSize || wr[dr + 1] == 0.0) continue;
    for (int dc = -1; dc <= 1; ++dc) {
      const int c = col + dc;
      if (c < 0 || c >= kSize || wc[dc + 1] == 0.0) continue;
      out[(r * kSize + c) * kChannels + channel] += static_cast<float>(wr[dr + 1] * wc[dc + 1]);
    }
  }
}

}  // namespace lesson::envs::maze
