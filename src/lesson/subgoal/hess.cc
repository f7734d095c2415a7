#include "lesson/subgoal/hess.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "lesson/util/distance.h"

namespace lesson::subgoal::hess {

void HessConfig::bind(OptionBinder& b) {
  b.set_prefix("hess.");
  constexpr double kBig = 1e12;
  constexpr int kMany = 1 << 30;
  b.add("round_every", &round_every, "phi trains in a round after every n-th episode", 1, kMany);
  b.add("round_steps", &round_steps, "Adam steps per phi round", 0, kMany);
  b.add("stable", &stable, "phi's loss adds the stability term weight * ||phi(s) - phi_old(s)||^2");
  b.add("stable_weight_start", &stable_weight_start, "the stability weight up to hess.stable_after", 0.0, kBig);
  b.add("stable_weight", &stable_weight, "the stability weight after episode hess.stable_after", 0.0, kBig);
  b.add("stable_after", &stable_after, "episode after which hess.stable_weight applies", 0, kMany);
  b.add("prioritized", &prioritized,
        "phi's triplets from the highest-loss positions, its stability states from all but the lowest "
        "(false: both uniform over the stored positions)");
  b.add("hi_ratio", &hi_ratio, "fraction of positions, highest last loss first, that triplets come from", 1e-9, 1.0);
  b.add("low_ratio", &low_ratio, "fraction of lowest-loss positions that stability states skip", 0.0, 1.0 - 1e-9);
  b.add("active", &active, "count-based subgoals with probability count_prob (false: the SAC policy's always)");
  b.add("cell", &cell, "side of the count grid in phi space", 1e-9, kBig);
  b.add("start_explore", &start_explore, "counts and count-based subgoals once the episode is past this", 0, kMany);
  b.add("candidates", &candidates, "buffer states drawn at each count-based decision", 1, 1 << 20);
  b.add("radius", &radius, "count-based candidates lie within this of phi(s)", 1e-9, kBig);
  b.add("potential_weight", &potential_weight, "weight of the success potential in the score", 0.0, kBig);
  b.add("potential_after", &potential_after, "the potential and the push apply once the episode is past this", 0, kMany);
  b.add("push", &push, "a count-based subgoal moves this much further from phi(s) (delta_r)", 0.0, kBig);
  b.add("future_every", &future_every, "the future-count table is rebuilt every n episodes", 1, kMany);
  b.add("gamma", &gamma, "discount of the future count", 0.0, 1.0);
  b.add("future_last_writer", &future_last_writer,
        "a cell hit by several states in one rebuild keeps the last one's count, as the reference's "
        "numpy += (false: their sum)");
  b.add("success_every", &success_every, "episodes per update of count_prob from the training success", 1, kMany);
  b.add("freeze_distance", &freeze_distance,
        "phi freezes once the missed distances of count-based subgoals over hess.success_every episodes sum "
        "below this (0: never)",
        0.0, kBig);
}

GridTable::Key GridTable::key(std::span<const float> z) const {
  if (z.size() != 2)
    throw std::invalid_argument(fmt::format("HESS grid: a point of {} coordinates (the grid is 2-D)", z.size()));
  return {static_cast<int64_t>(std::floor(z[0] / cell_)), static_cast<int64_t>(std::floor(z[1] / cell_))};
}

double GridTable::get(std::span<const float> z) const {
  const auto it = cells_.find(key(z));
  return it == cells_.end() ? empty_ : it->second;
}

void GridTable::add(std::span<const float> z, double amount) { cells_[key(z)] += amount; }

void GridTable::set(std::span<const float> z, double value) { cells_[key(z)] = value; }

void GridTable::state(rl::StateIo& io, const std::string& name) {
  std::vector<int64_t> keys;
  std::vector<double> values;
  if (!io.loading())
    for (const auto& [k, v] : cells_) {
      keys.push_back(k.first);
      keys.push_back(k.second);
      values.push_back(v);
    }
  int64_t n = static_cast<int64_t>(values.size());
  io.counters(name + ".cells", n);
  io.check_range(name + ".cells", "cells", n, 0, int64_t{1} << 32);
  keys.resize(2 * static_cast<size_t>(n));
  io.i64s(name + ".keys", keys.data(), keys.size());
  io.doubles(name + ".values", values);
  if (!io.loading()) return;
  if (values.size() != static_cast<size_t>(n))
    throw rl::CorruptState(fmt::format("entry '{}.values' holds {} values for {} cells", name, values.size(), n));
  cells_.clear();
  for (int64_t i = 0; i < n; ++i) cells_[{keys[2 * i], keys[2 * i + 1]}] = values[i];
}

double count_probability(double success_rate) {
  const double x = 10 * success_rate;
  return 1 / (1 + std::exp(-(1 - 2 * x)));
}

GridTable future_counts(const std::vector<std::vector<std::vector<float>>>& boundaries, const GridTable& visits,
                        double gamma, bool last_writer) {
  GridTable sums(visits.cell()), states(visits.cell());
  for (const auto& episode : boundaries) {
    std::vector<double> N(episode.size() + 1, 0.0);
    for (size_t j = episode.size(); j-- > 0;) N[j] = visits.get(episode[j]) + gamma * N[j + 1];
    for (size_t j = 0; j < episode.size(); ++j) {
      if (last_writer)
        sums.set(episode[j], N[j]);
      else
        sums.add(episode[j], N[j]);
      states.add(episode[j]);
    }
  }
  GridTable table(visits.cell(), /*empty=*/1.0);
  for (const auto& [k, n] : states.cells()) {
    const double sum = sums.cells().at(k);
    table.set(std::vector<float>{static_cast<float>((k.first + 0.5) * visits.cell()),
                                 static_cast<float>((k.second + 0.5) * visits.cell())},
              (sum + 1) / (n + 1));
  }
  return table;
}

double stable_loss(std::span<const float> phi, std::span<const float> phi_old) {
  if (phi.size() != phi_old.size() || phi.empty())
    throw std::invalid_argument(fmt::format("HESS stable loss: {} values against {}", phi.size(), phi_old.size()));
  double sum = 0;
  for (size_t i = 0; i < phi.size(); ++i) sum += double(phi[i] - phi_old[i]) * (phi[i] - phi_old[i]);
  return sum / static_cast<double>(phi.size());
}

double stable_coefficient(long episode, const HessConfig& c) {
  if (!c.stable || episode <= c.round_every) return 0.0;
  return episode > c.stable_after ? c.stable_weight : c.stable_weight_start;
}

RoundPositions round_positions(std::span<const float> priority, double hi_ratio, double low_ratio) {
  std::vector<size_t> order(priority.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return priority[a] < priority[b]; });
  const size_t n = order.size();
  const auto high = static_cast<size_t>(std::floor(hi_ratio * n)), low = static_cast<size_t>(std::floor(low_ratio * n));
  RoundPositions r;
  r.triplets.assign(order.end() - static_cast<std::ptrdiff_t>(high), order.end());
  r.stable.assign(order.begin() + static_cast<std::ptrdiff_t>(low), order.end());
  return r;
}

Selection select_subgoal(std::span<const float> phi_s, const std::vector<std::vector<float>>& candidates,
                         const GridTable& future, const GridTable& potential, long episode,
                         const SelectionConfig& c) {
  if (candidates.empty()) throw std::invalid_argument("HESS subgoal selection: no candidates");
  const bool with_potential = episode > c.potential_after;
  Selection s;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < candidates.size(); ++i) {
    const double d = l2_distance(candidates[i], phi_s);
    if (!(d > 0 && d < c.radius)) continue;
    const double score = c.future_weight * future.get(candidates[i]) +
                         (with_potential ? c.potential_weight * potential.get(candidates[i]) : 0.0);
    if (score < best) {  // the first of equal scores, as numpy's argmin
      best = score;
      s.index = i;
      s.in_radius = true;
    }
  }
  s.unpushed = candidates[s.index];
  s.subgoal = s.unpushed;
  if (with_potential && c.push != 0) {
    const double norm = l2_distance(s.unpushed, phi_s);
    if (norm > 0)  // the reference divides by it unguarded
      for (size_t k = 0; k < phi_s.size(); ++k)
        s.subgoal[k] = static_cast<float>(s.unpushed[k] + c.push * (s.unpushed[k] - phi_s[k]) / norm);
  }
  return s;
}

}  // namespace lesson::subgoal::hess
