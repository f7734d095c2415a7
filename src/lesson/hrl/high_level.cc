#include "lesson/hrl/high_level.h"

#include <algorithm>

namespace lesson::hrl {
namespace {

rl::SacConfig sac_config(const HighSection& c, int T) {
  rl::SacConfig s = c.sac;
  if (c.clamp_target) {  // Quirk A8: targets within [-T, 0]
    s.target_low = -T;
    s.target_high = 0.0;
  }
  return s;
}

}  // namespace

void absolute_subgoal(std::span<const float> base, std::span<const float> delta, double clip,
                      std::span<float> subgoal) {
  for (size_t j = 0; j < subgoal.size(); ++j)
    subgoal[j] = static_cast<float>(std::clamp<double>(base[j] + delta[j], -clip, clip));
}

HighLevel::HighLevel(int input_dim, int k, int T, const HighSection& config, Rng& init_rng)
    : config_(config),
      sac_(input_dim, k, config.abs_range, sac_config(config, T), init_rng),
      replay_(config.buffer_size, input_dim, k) {}

void HighLevel::choose(std::span<const float> x, long episode, Rng& explore_rng, Rng& sac_rng,
                       std::span<float> delta) {
  if (episode < config_.random_episodes) {
    for (auto& d : delta)
      d = static_cast<float>(explore_rng.uniform(-config_.abs_range, config_.abs_range));
    return;
  }
  sac_.act(x, delta, /*deterministic=*/false, sac_rng);
}

std::optional<rl::SacLosses> HighLevel::update(Rng& replay_rng, Rng& sac_rng,
                                               concurrency::Worker* worker) {
  const int b = config_.batch;
  if (replay_.size() <= b) return std::nullopt;
  return sac_.update_from(replay_, b, replay_rng, sac_rng, sampled_, worker);
}

void HighLevel::learner_state(rl::StateIo& io) {
  rl::StateIo own = io.scope("high");
  sac_.state(own);
}

void HighLevel::state(rl::StateIo& io) {
  learner_state(io);
  rl::StateIo buffer = io.scope("high_replay");
  replay_.state(buffer);
}

}  // namespace lesson::hrl
