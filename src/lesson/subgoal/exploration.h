// A hierarchical method's own choice of subgoals beside the high-level policy (HESS's
// count-based exploration, hess_explore.h): the trainer shows it every state of a training
// episode and asks it first at each decision. Methods without one (LESSON, Oracle) leave the
// subgoals to the policy.
#pragma once

#include <span>

#include "lesson/rl/replay.h"
#include "lesson/rl/state.h"
#include "lesson/subgoal/space.h"
#include "lesson/util/rng.h"

namespace lesson::subgoal {

class Exploration {
 public:
  virtual ~Exploration() = default;
  // Each state s_0 .. s_T of training episode `episode`, as phi(s) under the trainer's phi.
  virtual void visit(long episode, std::span<const float> phi_s) {}
  // At the decision of step t (t > 0: the previous interval ended at s_t), phi_s = phi(s_t).
  // True when it picks the subgoal (absolute, into subgoal); false leaves it to the policy.
  virtual bool choose(long episode, int t, std::span<const float> phi_s, const rl::EpisodeReplay& replay,
                      const Space& space, Rng& rng, std::span<float> subgoal) = 0;
  // The episode is stored; success: it reached its goal. Before phi's round of this episode.
  virtual void episode_done(long episode, bool success) {}
  // After phi's round of this episode (if one ran), with phi as it now is.
  virtual void after_phi_round(long episode, const rl::EpisodeReplay& replay, const Space& space) {}
  // Whether phi should stop learning for good (HESS's rule on missed count-based subgoals).
  virtual bool freezes_phi() const { return false; }
  // Logging (io/record.h): the progress.csv columns it writes, and its numbers of the episode
  // just collected (called once per training episode, after episode_done).
  virtual io::LogColumns log_columns() const { return {}; }
  virtual void record_episode(io::Record& row) {}
  virtual void state(rl::StateIo& io) {}
};

}  // namespace lesson::subgoal
