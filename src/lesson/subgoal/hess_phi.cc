#include "lesson/subgoal/hess_phi.h"

#include <fmt/format.h>

#include <algorithm>

namespace lesson::subgoal {

StablePhi::StablePhi(int obs_dim, const SlownessConfig& slowness, const hess::HessConfig& config,
                     int start_episode, Rng& init_rng)
    : net_(obs_dim, slowness, init_rng), config_(config), c_(slowness.c), start_episode_(start_episode) {}

int StablePhi::positions_per_episode(const rl::EpisodeReplay& replay) const {
  const int T = replay.layout().T;
  if (c_ < 1 || c_ > T)
    throw std::invalid_argument(fmt::format("HESS phi: the interval c = {} does not fit episodes of {} steps", c_, T));
  return T - c_ + 1;  // anchors t = 0 .. T - c, the negative s_t+c included
}

std::optional<UpdateStats> StablePhi::learn_after_episode(const rl::EpisodeReplay& replay, long episode, Rng& rng) {
  if (episode <= start_episode_ || episode % config_.round_every != 0 || replay.size() == 0 ||
      config_.round_steps == 0)
    return std::nullopt;
  const int P = positions_per_episode(replay), d = replay.layout().obs_dim, k = net_.dim();
  const size_t per_slot = static_cast<size_t>(P);
  if (priority_.empty()) priority_.assign(static_cast<size_t>(replay.capacity()) * per_slot, 1.f);
  const size_t n_positions = static_cast<size_t>(replay.size()) * per_slot;

  // The round's two sets of positions, fixed for the round.
  hess::RoundPositions sets;
  if (config_.prioritized) {
    sets = hess::round_positions(std::span<const float>(priority_.data(), n_positions), config_.hi_ratio,
                                 config_.low_ratio);
  } else {
    sets.triplets.resize(n_positions);
    for (size_t i = 0; i < n_positions; ++i) sets.triplets[i] = i;
    sets.stable = sets.triplets;
  }
  if (sets.triplets.empty()) sets.triplets.push_back(n_positions - 1);  // hi_ratio * n < 1
  const double weight = hess::stable_coefficient(episode, config_);
  const bool stable = weight > 0 && !sets.stable.empty();
  // phi_old: phi as the previous round left it, at every stored position.
  if (stable) {
    old_phi_.resize(n_positions * k);
    for (int slot = 0; slot < replay.size(); ++slot)
      net_.encode(replay.obs(slot, 0), P, old_phi_.data() + static_cast<size_t>(slot) * per_slot * k);
  }

  const int b = net_.batch();
  triplets_.anchor.resize(static_cast<size_t>(b) * d);
  triplets_.positive.resize(triplets_.anchor.size());
  triplets_.negative.resize(triplets_.anchor.size());
  stable_obs_.resize(static_cast<size_t>(b) * d);
  stable_target_.resize(static_cast<size_t>(b) * k);
  losses_.resize(b);
  drawn_.resize(b);
  UpdateStats mean;
  for (int step = 0; step < config_.round_steps; ++step) {
    for (int i = 0; i < b; ++i) {
      const size_t pos = sets.triplets[rng.below(sets.triplets.size())];
      const int slot = static_cast<int>(pos / per_slot), t = static_cast<int>(pos % per_slot);
      std::copy_n(replay.obs(slot, t), d, triplets_.anchor.begin() + static_cast<size_t>(i) * d);
      std::copy_n(replay.obs(slot, t + 1), d, triplets_.positive.begin() + static_cast<size_t>(i) * d);
      std::copy_n(replay.obs(slot, t + c_), d, triplets_.negative.begin() + static_cast<size_t>(i) * d);
      drawn_[i] = pos;
    }
    if (stable)
      for (int i = 0; i < b; ++i) {
        const size_t pos = sets.stable[rng.below(sets.stable.size())];
        const int slot = static_cast<int>(pos / per_slot), t = static_cast<int>(pos % per_slot);
        std::copy_n(replay.obs(slot, t), d, stable_obs_.begin() + static_cast<size_t>(i) * d);
        std::copy_n(old_phi_.data() + pos * k, k, stable_target_.begin() + static_cast<size_t>(i) * k);
      }
    const UpdateStats u = net_.learn_on(triplets_, b, stable_obs_.data(), stable_target_.data(), stable ? b : 0,
                                        weight, losses_.data());
    // The reference writes the round's losses back at its end, a later draw of a position over
    // an earlier one; the sets are fixed for the round, so writing each at once is the same.
    for (int i = 0; i < b; ++i) priority_[drawn_[i]] = losses_[i];
    const double n = step + 1;
    mean.loss += (u.loss - mean.loss) / n;
    mean.slowness += (u.slowness - mean.slowness) / n;
    mean.push += (u.push - mean.push) / n;
    mean.hinge_active += (u.hinge_active - mean.hinge_active) / n;
    mean.stable += (u.stable - mean.stable) / n;
  }
  mean.steps = config_.round_steps;
  return mean;
}

void StablePhi::state(rl::StateIo& io) {
  net_.state(io);
  // An export leaves the priorities out, as it leaves the replay's rows: they are training state
  // (loading one starts them afresh at 1, as a new run does).
  int64_t n = io.exported() && !io.loading() ? 0 : static_cast<int64_t>(priority_.size());
  io.counters("priorities.count", n);
  io.check_range("priorities.count", "the priority count", n, 0, int64_t{1} << 36);
  if (io.loading()) priority_.resize(static_cast<size_t>(n));
  io.floats("priorities", priority_.data(), static_cast<size_t>(n));
}

}  // namespace lesson::subgoal
