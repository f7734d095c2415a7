// The `flat.*` keys: FlatConfig, with its own bind() (flat_sac_config.cc), registered in exp/methods.cc.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/rl/sac.h"

namespace lesson::baselines {

// Flat SAC (phi.method = sac; baselines.md 1): one SAC over s + G acting in the env, on the
// env's reward, done (mask 0) at success only.
struct FlatConfig final : MethodSection {
  static constexpr std::string_view kPrefix = "flat";
  rl::SacConfig sac{.hidden = {256, 256}, .lr = 3e-4};
  int batch = 128;
  int buffer_size = 1'000'000;
  long random_steps = 10'000;  // uniformly random actions before the policy acts [ASSUMPTION]
  int updates_per_step = 1;    // updates once the buffer holds more than a batch
  // The SAC acts in [-1, 1]^n, and the env gets action_max times that (the critic sees unit
  // actions; the entropy is the unit box's). false: the policy's scale is the actuator bound,
  // as LESSON's SAC levels run; on the Ant (+-16) the critic then diverges (docs/results.md).
  bool unit_actions = true;

  std::unique_ptr<MethodSection> clone() const override { return std::make_unique<FlatConfig>(*this); }
  void bind(OptionBinder& binder) override;
};

}  // namespace lesson::baselines
