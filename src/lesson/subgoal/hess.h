// HESS's exploration machinery over a learned subgoal space (Li et al., ICLR 2022; the reference
// code read in docs/notes/hess-reference.md, whose section numbers the comments cite): visit
// counts on a grid in phi space, the "future count" table built from them, the success
// potential, count_prob from the training success, the count-based choice of a subgoal among
// buffer states, and phi's stability term with its schedule and the positions each training
// round draws from. Pure parts, on phi values the caller computes; the training loop that
// updates them at the reference's points is hrl's (issue 35).
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <utility>
#include <vector>

#include "lesson/rl/state.h"
#include "lesson/util/method_section.h"
#include "lesson/util/options.h"

namespace lesson::subgoal::hess {

// Every HESS key (`hess.*`), with the reference's values (its hier_sac.py constants). The three
// parts switch off one by one for the ablations: `stable` (the stability term), `prioritized`
// (phi's batches by their last triplet losses) and `active` (count-based subgoals).
struct HessConfig final : MethodSection {
  static constexpr std::string_view kPrefix = "hess";
  // phi's training: rounds of `round_steps` Adam steps after every `round_every`-th episode
  // (from episode > phi.start_episode), instead of one step per env step.
  int round_every = 100;
  int round_steps = 50'000;
  bool stable = true;              // + weight * ||phi(s) - phi_old(s)||^2 over stability states
  double stable_weight_start = 0.001;
  double stable_weight = 0.1;      // from the round after episode stable_after on
  int stable_after = 500;          // 1000 in the reference's image runs
  bool prioritized = true;         // triplets from the highest-loss hi_ratio, stability states
  double hi_ratio = 0.5;           // from all but the lowest-loss low_ratio
  double low_ratio = 0.3;
  // Counts and the active choice of subgoals.
  bool active = true;
  double cell = 3.0;               // grid side in phi space
  int start_explore = 100;         // counting and count-based subgoals once episode > this
  int candidates = 1000;           // buffer states drawn per count-based decision
  double radius = 20;
  double potential_weight = 10;
  int potential_after = 400;       // the potential in the score and the push, once episode > this
  double push = 5;                 // delta_r
  int future_every = 10;           // the future-count table is rebuilt every n episodes
  double gamma = 0.99;             // the future count's discount
  bool future_last_writer = true;  // the reference's last-writer-wins quirk (section 2)
  int success_every = 50;          // episodes per count_prob update (the reference's eval interval)
  double freeze_distance = 100;    // phi freezes once the missed distances of an interval's
                                   // count-based subgoals sum below this (0: never)
  std::unique_ptr<MethodSection> clone() const override { return std::make_unique<HessConfig>(*this); }
  void bind(OptionBinder& binder) override;
};

// A table over the cells of a square grid in phi space (side `cell`, 3.0 in HESS). A point's
// cell is floor(z_i / cell) per coordinate (towards -inf, as numpy's // on floats). The
// reference hashes the cell into six tables and reads the minimum: an exact count for any
// practical number of cells, which this map is. Cells never written read `empty` (0 for counts;
// 1 for the future-count table, whose entries are all (0 + 1) / (0 + 1) until written).
class GridTable {
 public:
  explicit GridTable(double cell = 3.0, double empty = 0.0) : cell_(cell), empty_(empty) {}
  using Key = std::pair<int64_t, int64_t>;
  Key key(std::span<const float> z) const;  // the cell of a 2-D point
  double get(std::span<const float> z) const;
  void add(std::span<const float> z, double amount = 1.0);
  void set(std::span<const float> z, double value);
  const std::map<Key, double>& cells() const { return cells_; }
  void clear() { cells_.clear(); }
  double cell() const { return cell_; }
  // The cells and their values, under name (resume continues with the same table).
  void state(rl::StateIo& io, const std::string& name);

 private:
  double cell_, empty_;
  std::map<Key, double> cells_;
};

// The probability that a decision's subgoal is count-based, from the fraction S of the last
// 50 training episodes that reached the goal (section 3): sigmoid(1 - 2x) with x = 10 S, so
// 0.731 at S = 0, 0.5 at 0.05, 0.269 at 0.1, 0.047 at 0.2.
double count_probability(double success_rate);

// The future-count table (section 2), rebuilt from scratch: `boundaries` holds, per buffer
// episode, phi of its states at t = c, 2c, ..., T (H states each, in order). Each state j gets
// N_j = n_j + gamma N_{j+1} (N_H = 0) with n_j its visit count; each cell becomes
// (N + 1) / (states in the cell + 1), and a cell with no such state reads 1. `last_writer` keeps the reference's quirk: within a
// rebuild a cell hit by several states holds the N of the last one (numpy's fancy-index +=),
// not their sum; false sums them (the intent).
GridTable future_counts(const std::vector<std::vector<std::vector<float>>>& boundaries, const GridTable& visits,
                        double gamma = 0.99, bool last_writer = true);

// phi's training in HESS (section 1): rounds at episodes 100, 200, ..., each many Adam steps on
// batches of triplets plus states for the stability term.
//
// The stability term of one batch: the mean over the batch and the dims of
// (phi(s) - phi_old(s))^2, phi_old being phi as the previous round left it.
double stable_loss(std::span<const float> phi, std::span<const float> phi_old);
// Its weight at the round of episode e: 0 in the first round (e <= round_every: the term is
// off), then stable_weight_start, and stable_weight once e > stable_after (the reference: 0.001,
// then 0.1 after episode 500, 1000 with images).
double stable_coefficient(long episode, const HessConfig& config);
// The positions a round draws from, from each position's last triplet loss `priority`: the
// triplet anchors from the highest-loss half (hi_ratio 0.5), the stability states from all but
// the lowest-loss 30 % (low_ratio 0.3: the reference's argsort(p)[0.3 N:], the 70 % highest,
// although its older sampler favoured low losses; see the note's section 6). Ties keep the
// positions' order (a stable sort; numpy's default is not, so the reference's first round,
// where every priority is 1, takes an arbitrary half).
struct RoundPositions {
  std::vector<size_t> triplets, stable;
};
RoundPositions round_positions(std::span<const float> priority, double hi_ratio = 0.5, double low_ratio = 0.3);

struct SelectionConfig {
  double radius = 20;            // candidates with 0 < ||phi(c) - phi(s)|| < radius
  double future_weight = 1;      // on the future count
  double potential_weight = 10;  // on the success potential, once episode > potential_after
  long potential_after = 400;
  double push = 5;               // delta_r: the subgoal moved this far further out, after potential_after
};

struct Selection {
  size_t index = 0;               // the candidate chosen
  bool in_radius = false;         // false: none was within the radius, the first candidate is taken
  std::vector<float> subgoal;     // absolute, after the push
  std::vector<float> unpushed;    // phi of the chosen candidate (the potential's key)
};

// The count-based subgoal (section 3, select_by_count): among candidates (phi of buffer states,
// drawn uniformly by the caller: 1000 in HESS), those within the radius of phi(s), the one with
// the lowest future_weight * future(c) + [episode > potential_after] potential_weight *
// potential(c); with none within the radius, the first candidate. After potential_after the
// subgoal is pushed `push` further along phi(c) - phi(s) (not noise, despite its name).
Selection select_subgoal(std::span<const float> phi_s, const std::vector<std::vector<float>>& candidates,
                         const GridTable& future, const GridTable& potential, long episode,
                         const SelectionConfig& config = {});

}  // namespace lesson::subgoal::hess
