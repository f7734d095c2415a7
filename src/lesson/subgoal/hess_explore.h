// HESS's active exploration (docs/notes/hess-reference.md, sections 2-3): visit counts on a grid
// in phi space, the future-count table rebuilt from them every hess.future_every episodes, the
// success potential (the distance by which each count-based subgoal was missed, summed in its
// cell), count_prob from the training success, and at each decision, with probability
// count_prob, the count-based subgoal: the buffer state within hess.radius of phi(s) whose cell
// scores lowest (hess.h select_subgoal). It also keeps HESS's rule that freezes phi once the
// count-based subgoals of hess.success_every episodes were missed by less than
// hess.freeze_distance in all.
#pragma once

#include <limits>
#include <vector>

#include "lesson/subgoal/exploration.h"
#include "lesson/subgoal/hess.h"

namespace lesson::subgoal {

class CountExploration final : public Exploration {
 public:
  CountExploration(const hess::HessConfig& config, int c);
  void visit(long episode, std::span<const float> phi_s) override;
  bool choose(long episode, int t, std::span<const float> phi_s, const rl::EpisodeReplay& replay, const Space& space,
              Rng& rng, std::span<float> subgoal) override;
  void episode_done(long episode, bool success) override;
  void after_phi_round(long episode, const rl::EpisodeReplay& replay, const Space& space) override;
  bool freezes_phi() const override { return frozen_; }
  // count_prob: the probability in force in the episode's decisions; count_subgoals: the share
  // of them that took a count-based subgoal; phi_frozen: 1 once the miss rule froze phi (from
  // the episode whose misses froze it).
  io::LogColumns log_columns() const override { return {{"count_prob"}, {"count_subgoals"}, {"phi_frozen", 0}}; }
  void record_episode(io::Record& row) override;
  // The probability that a decision is count-based, from the training success.
  double choice_probability() const { return count_prob_; }
  void state(rl::StateIo& io) override;

  const hess::GridTable& visits() const { return visits_; }
  const hess::GridTable& future() const { return future_; }
  const hess::GridTable& potential() const { return potential_; }

 private:
  hess::HessConfig config_;
  hess::SelectionConfig selection_;
  int c_;
  hess::GridTable visits_, future_, potential_;
  bool future_built_ = false, frozen_ = false;
  double count_prob_ = 1.0, missed_sum_ = 0;
  long successes_ = 0;
  // Of the episode being collected, for its log row.
  int decisions_ = 0, choices_ = 0;
  double decision_count_prob_ = std::numeric_limits<double>::quiet_NaN();
  // The episode's last decision, when it was count-based (the potential is written at the next).
  bool last_chosen_ = false;
  std::vector<float> last_subgoal_, last_unpushed_;
  // Scratch.
  std::vector<float> rows_, phis_;
};

}  // namespace lesson::subgoal
