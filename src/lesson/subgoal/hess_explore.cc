#include "lesson/subgoal/hess_explore.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lesson/util/distance.h"

namespace lesson::subgoal {

CountExploration::CountExploration(const hess::HessConfig& config, int c)
    : config_(config),
      selection_{.radius = config.radius,
                 .future_weight = 1,
                 .potential_weight = config.potential_weight,
                 .potential_after = config.potential_after,
                 .push = config.push},
      c_(c),
      visits_(config.cell),
      future_(config.cell),  // empty (0 everywhere) until its first rebuild
      potential_(config.cell) {}

void CountExploration::visit(long episode, std::span<const float> phi_s) {
  if (episode > config_.start_explore) visits_.add(phi_s);
}

bool CountExploration::choose(long episode, int t, std::span<const float> phi_s, const rl::EpisodeReplay& replay,
                              const Space& space, Rng& rng, std::span<float> subgoal) {
  if (t == 0) last_chosen_ = false;
  if (last_chosen_) {  // the previous interval's count-based subgoal, missed by d
    const double d = l2_distance(last_subgoal_, phi_s);
    potential_.add(last_unpushed_, d);
    missed_sum_ += d;
  }
  last_chosen_ = false;
  ++decisions_;
  decision_count_prob_ = count_prob_;
  if (episode <= config_.start_explore || replay.size() == 0) return false;
  if (!(rng.uniform() < count_prob_)) return false;
  // Candidates: buffer states, the episode and the step uniform (with replacement).
  const auto& l = replay.layout();
  const int n = config_.candidates, k = space.dim();
  rows_.resize(static_cast<size_t>(n) * l.obs_dim);
  for (int i = 0; i < n; ++i) {
    const int slot = static_cast<int>(rng.below(replay.size())), step = static_cast<int>(rng.below(l.T));
    std::copy_n(replay.obs(slot, step), l.obs_dim, rows_.begin() + static_cast<size_t>(i) * l.obs_dim);
  }
  phis_.resize(static_cast<size_t>(n) * k);
  space.encode(rows_.data(), n, phis_.data());
  std::vector<std::vector<float>> candidates(n);
  for (int i = 0; i < n; ++i) candidates[i].assign(phis_.begin() + i * k, phis_.begin() + (i + 1) * k);
  const hess::Selection s = hess::select_subgoal(phi_s, candidates, future_, potential_, episode, selection_);
  std::copy(s.subgoal.begin(), s.subgoal.end(), subgoal.begin());
  last_subgoal_ = s.subgoal;
  last_unpushed_ = s.unpushed;
  last_chosen_ = true;
  ++choices_;
  return true;
}

void CountExploration::record_episode(io::Record& row) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  row.set("count_prob", decision_count_prob_);
  row.set("count_subgoals", decisions_ > 0 ? static_cast<double>(choices_) / decisions_ : kNaN);
  row.set("phi_frozen", frozen_ ? 1 : 0);
  decisions_ = choices_ = 0;
  decision_count_prob_ = kNaN;
}

void CountExploration::episode_done(long episode, bool success) {
  if (success) ++successes_;
  if (episode == 0 || episode % config_.success_every != 0) return;
  count_prob_ = hess::count_probability(static_cast<double>(successes_) / config_.success_every);
  successes_ = 0;
  if (episode > config_.start_explore && config_.freeze_distance > 0 && missed_sum_ < config_.freeze_distance)
    frozen_ = true;
  missed_sum_ = 0;
}

void CountExploration::after_phi_round(long episode, const rl::EpisodeReplay& replay, const Space& space) {
  if (episode <= config_.start_explore || episode % config_.future_every != 0 || replay.size() == 0) return;
  // phi of each stored episode's states at t = c, 2c, ..., H c (H = T / c), with phi as it now is.
  const auto& l = replay.layout();
  const int H = l.T / c_, k = space.dim();
  rows_.resize(static_cast<size_t>(replay.size()) * H * l.obs_dim);
  for (int slot = 0; slot < replay.size(); ++slot)
    for (int j = 0; j < H; ++j)
      std::copy_n(replay.obs(slot, (j + 1) * c_), l.obs_dim,
                  rows_.begin() + (static_cast<size_t>(slot) * H + j) * l.obs_dim);
  phis_.resize(static_cast<size_t>(replay.size()) * H * k);
  space.encode(rows_.data(), replay.size() * H, phis_.data());
  std::vector<std::vector<std::vector<float>>> boundaries(replay.size(), std::vector<std::vector<float>>(H));
  for (int slot = 0; slot < replay.size(); ++slot)
    for (int j = 0; j < H; ++j) {
      const auto at = phis_.begin() + (static_cast<size_t>(slot) * H + j) * k;
      boundaries[slot][j].assign(at, at + k);
    }
  future_ = hess::future_counts(boundaries, visits_, config_.gamma, config_.future_last_writer);
  future_built_ = true;
}

void CountExploration::state(rl::StateIo& io) {
  io.counters("hess.counters", successes_, future_built_, frozen_);
  std::vector<double> values{count_prob_, missed_sum_};
  io.doubles("hess.values", values);
  if (io.loading()) {
    if (values.size() != 2) throw rl::CorruptState("entry 'hess.values' does not hold count_prob and the missed sum");
    count_prob_ = values[0];
    missed_sum_ = values[1];
    future_ = hess::GridTable(config_.cell, future_built_ ? 1.0 : 0.0);
  }
  visits_.state(io, "hess.visits");
  future_.state(io, "hess.future");
  potential_.state(io, "hess.potential");
}

}  // namespace lesson::subgoal
