// The `nor.*` keys: NorConfig, with its own bind() (nor_config.cc), registered in exp/methods.cc.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/rl/td3.h"

namespace lesson::baselines {

// NOR (phi.method = nor; baselines.md 3, its minimal faithful version 3.7): efficient-hrl's
// hierarchy over the LESSON envs. Two TD3 levels; the high level picks a goal g in a learned 2-d
// space z = f(s) every c steps, relative to f(s) and carried as g + f(s_t) - f(s_t+1); the low
// level is rewarded -||f(s') - f(s) - g|| with the current f.
struct NorConfig final : MethodSection {
  static constexpr std::string_view kPrefix = "nor";
  int c = 10;                 // meta period, as NOR ran it (LESSON's c is a variant)
  int dim = 2;                // of z = f(s), the goal space (NChain's Fig. 2b: 1)
  double high_range = 10;     // the meta action box +-range
  double high_noise = 5;      // N(0, sigma^2) on the meta action, clipped to the box
  int random_episodes = 0;    // meta actions uniform in the box for this many episodes (NChain: all)
  double low_noise = 1.0 / 30;  // low-level N(0, sigma^2), sigma relative to the action bound
  rl::Td3Config high, low;
  int batch = 100;              // low, high and representation minibatches
  int low_buffer = 200'000, meta_buffer = 200'000;
  int initial_episodes = 5;     // collected with the noisy untrained policy before any update
  int high_update_every = 10;   // env steps per high-level update
  bool off_policy_correction = true;
  int correction_samples = 8;   // candidate goals drawn, besides their mean and the original
  std::vector<int> f_hidden{100, 100}, psi_hidden{400, 300};
  double repr_lr = 1e-4;
  double repr_tau = 2.0, repr_kappa = 0.1;
  int repr_memory = 1024;
  double repr_horizon_gamma = 0.99;

  std::unique_ptr<MethodSection> clone() const override { return std::make_unique<NorConfig>(*this); }
  void bind(OptionBinder& binder) override;
};

}  // namespace lesson::baselines
