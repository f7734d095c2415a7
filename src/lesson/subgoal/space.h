// Subgoal spaces (docs/design.md): the map phi from observations to the space the high level picks
// subgoals in. LESSON learns phi with the slowness objective (slowness.h); Oracle and the
// NChain bit selectors are fixed coordinate selections (fixed_features.h).
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "lesson/io/record.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::subgoal {

struct UpdateStats {
  double loss = 0, slowness = 0, push = 0;
  double hinge_active = 0;  // fraction of triplets whose margin term is active
  double stable = 0;        // HESS's stability term, unweighted (0 without it)
  long steps = 1;           // Adam steps these are the means of
};

class Space {
 public:
  virtual ~Space() = default;
  virtual std::string name() const = 0;
  virtual int dim() const = 0;
  // phi for n observations (rows of obs_dim floats), without autograd.
  virtual void encode(const float* obs, int n, float* out) const = 0;
  void encode_one(std::span<const float> obs, std::span<float> out) const {
    encode(obs.data(), 1, out.data());
  }
  virtual bool learnable() const { return false; }
  // Whether its values are the world position x, y (a subgoal is then a point in the maze, which
  // `viz --video` draws as a ball); false for learned and bit spaces.
  virtual bool world_position() const { return false; }
  // One representation update from the episode buffer (no-op for fixed spaces), in two halves:
  // sample() draws the batch (the only use of rng), learn() takes the gradient step on it. The
  // trainer draws in stream order on its main thread and may learn beside the env step.
  virtual void sample(const rl::EpisodeReplay& replay, Rng& rng) {}
  virtual UpdateStats learn() { return {}; }
  UpdateStats update(const rl::EpisodeReplay& replay, Rng& rng) {
    sample(replay, rng);
    return learn();
  }
  // Whether it learns by sample()/learn() beside each env step; false for a space that learns
  // in rounds between episodes (HESS's), or not at all.
  virtual bool learns_per_step() const { return learnable(); }
  // After training episode `episode` (0-based) is stored: a space that learns in rounds takes
  // its round here and returns the round's means; nullopt when no round was due.
  virtual std::optional<UpdateStats> learn_after_episode(const rl::EpisodeReplay& replay, long episode,
                                                         Rng& rng) {
    return std::nullopt;
  }
  // Logging (io/record.h): the progress.csv columns a space writes beyond the shared phi_* ones,
  // and its part of one update's numbers (`seen` updates came before it in the episode).
  virtual io::LogColumns log_columns() const { return {}; }
  virtual void record_update(io::Record& row, const UpdateStats& update, double seen) const {}
  // Multiply-adds of one update (0 for fixed spaces), for GFLOP/s accounting.
  virtual int64_t macs_per_update() const { return 0; }
  // Its checkpointed state, one list for both directions (rl/state.h).
  virtual void state(rl::StateIo& io) {}
  // Transfer (algorithm.md 2.11, 5.5): what defines phi, from another run's state; optimizers fresh.
  virtual void load_transfer(rl::StateIo& io) { state(io); }
};

}  // namespace lesson::subgoal
