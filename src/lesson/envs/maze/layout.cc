#include "lesson/envs/maze/layout.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace lesson::envs::maze {

bool is_movable(Cell c) { return static_cast<int>(c) >= 11 && static_cast<int>(c) <= 18; }
bool moves_x(Cell c) {
  return c == Cell::kMoveX || c == Cell::kMoveXY || c == Cell::kMoveXZ || c == Cell::kMoveXYZ ||
         c == Cell::kSpinXY;
}
bool moves_y(Cell c) {
  return c == Cell::kMoveY || c == Cell::kMoveXY || c == Cell::kMoveYZ || c == Cell::kMoveXYZ ||
         c == Cell::kSpinXY;
}
bool falls(Cell c) {
  return c == Cell::kMoveZ || c == Cell::kMoveXZ || c == Cell::kMoveYZ || c == Cell::kMoveXYZ;
}

namespace {
constexpr Cell W = Cell::kWall, _ = Cell::kFree, R = Cell::kRobot, G = Cell::kGoal,
               C = Cell::kChasm, XY = Cell::kMoveXY, YZ = Cell::kMoveYZ;

// The paper's layouts (environments.md 4.1-4.4), row 0 first.
const std::vector<std::vector<Cell>> kMaze1 = {
    {W, W, W, W, W},
    {W, R, _, _, W},
    {W, W, W, _, W},
    {W, G, _, _, W},
    {W, W, W, W, W},
};
const std::vector<std::vector<Cell>> kPush = {
    {W, W, W, W, W},
    {W, _, R, W, W},
    {W, _, XY, _, W},
    {W, W, G, W, W},
    {W, W, W, W, W},
};
const std::vector<std::vector<Cell>> kFall = {
    {W, W, W, W},
    {W, R, _, W},
    {W, _, YZ, W},
    {W, C, C, W},
    {W, G, _, W},
    {W, W, W, W},
};
const std::vector<std::vector<Cell>> kFourRooms = {
    {W, W, W, W, W, W, W, W, W, W, W},
    {W, _, _, _, _, W, _, _, _, _, W},
    {W, _, R, _, _, W, _, _, _, _, W},
    {W, _, _, _, _, _, _, _, _, _, W},
    {W, _, _, _, _, W, _, _, _, _, W},
    {W, W, _, W, W, W, W, W, _, W, W},
    {W, _, _, _, _, W, _, _, _, _, W},
    {W, _, _, _, _, W, _, _, _, _, W},
    {W, _, _, _, _, _, _, _, _, _, W},
    {W, _, _, _, _, W, _, _, _, G, W},
    {W, W, W, W, W, W, W, W, W, W, W},
};
}  // namespace

std::vector<std::string> Layout::names() { return {"maze1", "push", "fall", "fourrooms"}; }

Layout Layout::named(const std::string& name, double scaling) {
  if (name == "maze1") return Layout(name, kMaze1, scaling, false);
  if (name == "push") return Layout(name, kPush, scaling, true);
  if (name == "fall") return Layout(name, kFall, scaling, false);
  if (name == "fourrooms") return Layout(name, kFourRooms, scaling, false);
  throw std::invalid_argument(
      fmt::format("unknown layout '{}'; valid: maze1, push, fall, fourrooms", name));
}

Layout::Layout(std::string name, std::vector<std::vector<Cell>> grid, double scaling,
               bool closed_square_tests)
    : name_(std::move(name)),
      grid_(std::move(grid)),
      scaling_(scaling),
      closed_square_tests_(closed_square_tests) {
  if (!(scaling_ > 0)) throw std::invalid_argument("maze scaling must be positive");
  for (int i = 0; i < rows(); ++i) {
    if (static_cast<int>(grid_[i].size()) != cols())
      throw std::invalid_argument(fmt::format("layout '{}': ragged row {}", name_, i));
    for (int j = 0; j < cols(); ++j) {
      if (grid_[i][j] == Cell::kRobot) robot_ = {i, j};
      if (grid_[i][j] == Cell::kGoal) goal_ = {i, j};
    }
  }
  if (robot_.row < 0) throw std::invalid_argument(fmt::format("layout '{}' has no 'r'", name_));
}

std::pair<double, double> Layout::center(int row, int col) const {
  return {(col - robot_.col) * scaling_, (row - robot_.row) * scaling_};
}

double Layout::x_low() const { return (0.5 - robot_.col) * scaling_; }
double Layout::x_high() const { return (cols() - 1.5 - robot_.col) * scaling_; }
double Layout::y_low() const { return (0.5 - robot_.row) * scaling_; }
double Layout::y_high() const { return (rows() - 1.5 - robot_.row) * scaling_; }

bool Layout::elevated() const {
  for (const auto& row : grid_)
    for (Cell c : row)
      if (c == Cell::kChasm) return true;
  return false;
}

bool Layout::has_movable() const {
  for (const auto& row : grid_)
    for (Cell c : row)
      if (is_movable(c)) return true;
  return false;
}

std::vector<double> Layout::hard_goal() const {
  if (goal_.row < 0) throw std::logic_error(fmt::format("layout '{}' has no 'g'", name_));
  auto [x, y] = center(goal_.row, goal_.col);
  std::vector<double> g{x, y};
  if (elevated()) g.push_back(height_offset() + 0.5);
  return g;
}

CellIndex Layout::lookup(double x, double y) const {
  return {robot_.row + static_cast<int>(std::ceil(y / scaling_ - 0.5)),
          robot_.col + static_cast<int>(std::ceil(x / scaling_ - 0.5))};
}

bool Layout::in_wall(double x, double y) const {
  return in_cell_where(x, y, [](Cell c) { return c == Cell::kWall; });
}

bool Layout::valid_goal(double x, double y) const {
  return !in_cell_where(x, y, [](Cell c) { return c == Cell::kWall || c == Cell::kChasm; });
}

std::string Layout::draw() const {
  std::string out = "     ";
  for (int j = 0; j < cols(); ++j) out += fmt::format("{:>3}", j);
  out += "   (columns: +x; rows: +y, downward)\n";
  for (int i = 0; i < rows(); ++i) {
    out += fmt::format("{:>3}  ", i);
    for (int j = 0; j < cols(); ++j) {
      const Cell c = grid_[i][j];
      std::string glyph;
      switch (c) {
        case Cell::kWall: glyph = "#"; break;
        case Cell::kFree: glyph = "."; break;
        case Cell::kRobot: glyph = "r"; break;
        case Cell::kGoal: glyph = "g"; break;
        case Cell::kChasm: glyph = "~"; break;
        default: glyph = "B"; break;
      }
      out += fmt::format("{:>3}", glyph);
    }
    out += '\n';
  }
  out += "  # wall  . floor  r start  g hard goal  ~ chasm  B movable block\n";
  return out;
}

}  // namespace lesson::envs::maze
