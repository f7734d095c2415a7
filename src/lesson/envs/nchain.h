// NChain (environments.md 8): a chain of n states, binary-encoded, with action slip.
#pragma once

#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/util/options.h"

namespace lesson::envs {

struct NChainOptions {
  int n = 64;
  double slip = 0.1;
  int max_episode_steps = 0;  // 0: n + 10, as the reference registers it (env.max_episode_steps)

  void bind(OptionBinder& binder);  // env.nchain_n, env.nchain_slip
};

class NChain final : public GoalEnv {
 public:
  explicit NChain(const NChainOptions& options = {});

  int state() const { return state_; }
  double slip() const { return options_.slip; }
  // Fraction of the n states visited since construction (never cleared: Quirk E7).
  double coverage() const { return static_cast<double>(visited_count_) / options_.n; }
  int visited_count() const { return visited_count_; }

  std::vector<uint8_t> extra_state() const override;
  double compute_reward(std::span<const float> achieved,
                        std::span<const float> desired) const override;
  void set_extra_state(const std::vector<uint8_t>& state) override;

  static constexpr double kSmallReward = 0.001;
  static constexpr double kLargeReward = 1.0;

 protected:
  void reset_impl() override;
  std::pair<double, bool> step_impl(std::span<const float> action) override;

 private:
  void visit(int s);
  void write_obs();

  NChainOptions options_;
  int bits_;
  int state_ = 0;
  std::vector<bool> visited_;
  int visited_count_ = 0;
};

}  // namespace lesson::envs
