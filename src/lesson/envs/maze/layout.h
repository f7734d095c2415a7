// Maze layouts as data tables (environments.md 3-4) and the position tests built on them.
//
// Cell (i, j) = (row, column). World x follows the column and y the row, and the maze is built
// around the robot: the robot's start cell is centred on the world origin.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace lesson::envs::maze {

enum class Cell : int {
  kChasm = -1,
  kFree = 0,
  kWall = 1,
  kRobot = 2,  // robot start cell (free floor)
  kGoal = 3,   // hard-goal marker (free floor)
  kMoveX = 11,
  kMoveY = 12,
  kMoveZ = 13,
  kMoveXY = 14,
  kMoveXZ = 15,
  kMoveYZ = 16,
  kMoveXYZ = 17,
  kSpinXY = 18,
};

bool is_movable(Cell c);
bool moves_x(Cell c);
bool moves_y(Cell c);
bool falls(Cell c);  // has a z joint

struct CellIndex {
  int row, col;
};

class Layout {
 public:
  // One of: "maze1" (U-maze), "push", "fall", "fourrooms" (11x11). scaling: world units per cell.
  static Layout named(const std::string& name, double scaling = 4.0);
  static std::vector<std::string> names();

  Layout(std::string name, std::vector<std::vector<Cell>> grid, double scaling,
         bool closed_square_tests);

  const std::string& name() const { return name_; }
  int rows() const { return static_cast<int>(grid_.size()); }
  int cols() const { return static_cast<int>(grid_[0].size()); }
  Cell at(int row, int col) const { return grid_[row][col]; }
  double scaling() const { return scaling_; }
  CellIndex robot_cell() const { return robot_; }
  CellIndex goal_cell() const { return goal_; }

  // World centre of cell (row, col).
  std::pair<double, double> center(int row, int col) const;
  // Interior of the outer wall ring (environments.md 2.1): the goal box.
  double x_low() const, x_high() const, y_low() const, y_high() const;

  bool elevated() const;     // any chasm: the floor is raised on platforms
  bool has_movable() const;  // any movable block (changes contact softness, E8)
  double height_offset() const { return elevated() ? 0.5 * scaling_ : 0.0; }
  // Goal dimension: 3 (x, y, z) for elevated mazes, else 2.
  int goal_dim() const { return elevated() ? 3 : 2; }
  // The fixed evaluation goal: centre of the 'g' cell (+ z = height_offset + 0.5 if elevated).
  std::vector<double> hard_goal() const;

  // The reference's ceil-based cell lookup (half-open cells, environments.md 3.4).
  CellIndex lookup(double x, double y) const;
  // Is (x, y) inside a cell of a kind that `pred` accepts? Closed-square test for Push
  // (E10), cell lookup otherwise.
  template <class Pred>
  bool in_cell_where(double x, double y, Pred pred) const;

  // Collision test for the manual revert (walls only).
  bool in_wall(double x, double y) const;
  // Goal validity for training goals: not on a wall or chasm.
  bool valid_goal(double x, double y) const;

  // Text drawing, row 0 first (so +y points down the page).
  std::string draw() const;

 private:
  std::string name_;
  std::vector<std::vector<Cell>> grid_;
  double scaling_;
  bool closed_square_tests_;
  CellIndex robot_{-1, -1}, goal_{-1, -1};
};

template <class Pred>
bool Layout::in_cell_where(double x, double y, Pred pred) const {
  if (closed_square_tests_) {
    const double half = 0.5 * scaling_;
    for (int i = 0; i < rows(); ++i)
      for (int j = 0; j < cols(); ++j) {
        if (!pred(grid_[i][j])) continue;
        auto [cx, cy] = center(i, j);
        if (x - cx <= half && cx - x <= half && y - cy <= half && cy - y <= half) return true;
      }
    return false;
  }
  const CellIndex c = lookup(x, y);
  if (c.row < 0 || c.row >= rows() || c.col < 0 || c.col >= cols()) return false;
  return pred(grid_[c.row][c.col]);
}

}  // namespace lesson::envs::maze
