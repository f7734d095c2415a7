#include "lesson/baselines/flat_sac_config.h"

namespace lesson::baselines {

void FlatConfig::bind(OptionBinder& b) {
  [[maybe_unused]] constexpr double kBig = 1e12;
  b.set_prefix("flat.");
  hrl::bind_sac(b, sac, "flat SAC: ");
  b.add("batch", &batch, "flat SAC: batch size", 1, 1 << 20);
  b.add("buffer_size", &buffer_size, "flat SAC: replay capacity (transitions)", 1, 1 << 30);
  b.add("random_steps", &random_steps,
        "flat SAC: env steps of uniformly random actions before the policy acts", 0,
        10'000'000'000L);
  b.add("updates_per_step", &updates_per_step,
        "flat SAC: updates per env step, once the buffer holds more than a batch", 0, 1 << 20);
  b.add("unit_actions", &unit_actions,
        "flat SAC (and DCO's options): act in [-1, 1]^n, scaled to the actuator bound at the env; "
        "false: the policy's scale is the bound itself (the Ant's +-16 reaches the critic)");
  b.set_prefix("");
}

}  // namespace lesson::baselines
