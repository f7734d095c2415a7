// The `dco.*` keys: DcoConfig, with its own bind() (dco_config.cc), registered in exp/methods.cc.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/rl/sac.h"

namespace lesson::baselines {

// Online DCO (phi.method = dco; baselines.md 4.5, our layout): the primitive option o0 (the
// flat learner, flat.* keys) and num_options covering options, each a task-agnostic SAC on s
// that descends a frozen eigenfunction f_i, under a DQN over the applicable options on s + G.
// Every value below baselines.md 4.5 leaves open is marked [ASSUMPTION] in baselines/dco.h.
struct DcoConfig final : MethodSection {
  static constexpr std::string_view kPrefix = "dco";
  int num_options = 4;                  // covering options o1..on (o0, the primitive, besides)
  long first_option_steps = 50'000;     // env steps before the first covering option
  long option_every_steps = 250'000;    // and between the next ones
  int max_option_steps = 50;            // a covering option's cap (c_max)
  // The eigenfunctions f_i (baselines.md 4.2), each trained once when its option is created.
  std::vector<int> f_hidden{64, 64};
  std::string f_loss = "laplacian";     // laplacian, paper (baselines.md 4.2) or code (Jinnai's, y = f(s'))
  double f_lr = 1e-3;
  int f_window = 100'000;               // the most recent low-level transitions it trains on
  int f_batches = 1000, f_batch = 128;
  double f_beta = 2.0, f_delta = 0.05;
  int threshold_states = 10'000;        // the most recent states the percentiles are taken over
  double lower_quantile = 0.1;          // termination set: f(s) < this percentile
  double upper_quantile = 0.9;          // kept for the record (init_all ignores it)
  // The covering options' policies: SAC on s with r = f(s) - f(s').
  rl::SacConfig option{.hidden = {256, 256}, .lr = 3e-4};
  int option_batch = 128;
  int option_update_every = 4;          // env steps per update of each covering option
  int option_initial_updates = 1000;    // updates of a new option's SAC at its creation
  bool add_env_reward = false;          // r = f(s) - f(s') + r_env (the code form)
  bool option_done_at_termination = true;  // mask 0 where f(s') < lower (the option ends there)
  // The policy over options: a DQN on s + G.
  std::vector<int> high_hidden{256, 256};
  double high_lr = 1e-4, high_gamma = 0.99, high_tau = 0.005;
  int high_batch = 128;
  int high_buffer = 200'000;            // option-level transitions
  int high_update_every = 1;            // env steps per DQN update
  std::string high_loss = "huber";      // huber (delta 1) or mse
  double epsilon_start = 1.0, epsilon_end = 0.1;
  long epsilon_steps = 1'000'000;       // linear decay over these env steps

  std::unique_ptr<MethodSection> clone() const override { return std::make_unique<DcoConfig>(*this); }
  void bind(OptionBinder& binder) override;
};

}  // namespace lesson::baselines
