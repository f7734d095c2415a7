// Fixed subgoal spaces: phi(s) = selected raw coordinates, never trained.
//   Oracle = the robot's (x, y) (observation entries 0, 1);
//   NChain lowest bit = entry 0; NChain random bit = one entry drawn once per run (algorithm.md 4.3).
#pragma once

#include <vector>

#include "lesson/subgoal/space.h"

namespace lesson::subgoal {

class FixedFeatures final : public Space {
 public:
  // world_position: the indices are the maze's x, y (the Oracle).
  FixedFeatures(std::string name, int obs_dim, std::vector<int> indices, bool world_position = false);
  bool world_position() const override { return world_position_; }
  std::string name() const override { return name_; }
  int dim() const override { return static_cast<int>(indices_.size()); }
  void encode(const float* obs, int n, float* out) const override;
  const std::vector<int>& indices() const { return indices_; }
  // The indices: a random bit's draw is part of the run.
  void state(rl::StateIo& io) override;

 private:
  std::string name_;
  int obs_dim_;
  std::vector<int> indices_;
  bool world_position_ = false;
};

}  // namespace lesson::subgoal
