#include "lesson/baselines/dco_config.h"

namespace lesson::baselines {

void DcoConfig::bind(OptionBinder& b) {
  [[maybe_unused]] constexpr double kBig = 1e12;
  b.set_prefix("dco.option_");
  hrl::bind_sac(b, option, "DCO covering options: ");
  b.set_prefix("dco.");
  constexpr long kSteps = 10'000'000'000L;
  b.add("num_options", &num_options, "DCO: covering options created (besides the primitive o0)", 0, 64);
  b.add("first_option_steps", &first_option_steps, "DCO: env steps before the first covering option", 1, kSteps);
  b.add("option_every_steps", &option_every_steps, "DCO: env steps between covering options", 1, kSteps);
  b.add("max_option_steps", &max_option_steps, "DCO: a covering option runs at most this many env steps", 1,
        1 << 20);
  b.add("f_hidden", &f_hidden, "DCO: hidden widths of each eigenfunction f_i", 1, 1 << 16);
  b.add("f_loss", &f_loss,
        "DCO: eigenfunction loss: laplacian (Wu et al.'s objective for (1, f): E f = 0, E f^2 = delta), paper (baselines.md "
        "4.2's display; its minimiser is a constant) or code (Jinnai's, y = f(s') fixed)",
        {"laplacian", "paper", "code"});
  b.add("f_lr", &f_lr, "DCO: Adam learning rate of f_i", 0.0, 1.0);
  b.add("f_window", &f_window, "DCO: f_i trains on this many most recent low-level transitions", 2, 1 << 30);
  b.add("f_batches", &f_batches, "DCO: minibatches f_i trains on (once, at its creation)", 1, 1 << 24);
  b.add("f_batch", &f_batch, "DCO: eigenfunction minibatch", 1, 1 << 20);
  b.add("f_beta", &f_beta, "DCO: weight beta of the repulsive (orthonormality) term", 0.0, kBig);
  b.add("f_delta", &f_delta, "DCO: delta of the repulsive term", 0.0, kBig);
  b.add("threshold_states", &threshold_states, "DCO: most recent states the f_i percentiles are taken over", 1,
        1 << 30);
  b.add("lower_quantile", &lower_quantile, "DCO: an option terminates where f_i(s) < this quantile of f_i", 0.0,
        1.0);
  b.add("upper_quantile", &upper_quantile, "DCO: the upper quantile of f_i (recorded; init_all ignores it)", 0.0,
        1.0);
  b.add("option_batch", &option_batch, "DCO: covering options' SAC minibatch", 1, 1 << 20);
  b.add("option_update_every", &option_update_every, "DCO: env steps per SAC update of each covering option", 1,
        1 << 20);
  b.add("option_initial_updates", &option_initial_updates,
        "DCO: SAC updates a covering option takes on the replay at its creation", 0, 1 << 24);
  b.add("add_env_reward", &add_env_reward, "DCO: covering options' reward f(s) - f(s') + r_env (the code form)");
  b.add("option_done_at_termination", &option_done_at_termination,
        "DCO: covering options' targets do not bootstrap past their termination set (mask 0 where f(s') < lower)");
  b.add("high_hidden", &high_hidden, "DCO: hidden widths of the DQN over options", 1, 1 << 16);
  b.add("high_lr", &high_lr, "DCO: DQN Adam learning rate", 0.0, 1.0);
  b.add("high_gamma", &high_gamma, "DCO: DQN discount per env step (gamma^n over an n-step option)", 0.0, 1.0);
  b.add("high_tau", &high_tau, "DCO: DQN target-network smoothing per update", 0.0, 1.0);
  b.add("high_batch", &high_batch, "DCO: DQN minibatch of option-level transitions", 1, 1 << 20);
  b.add("high_buffer", &high_buffer, "DCO: option-level replay capacity", 1, 1 << 30);
  b.add("high_update_every", &high_update_every, "DCO: env steps per DQN update", 1, 1 << 20);
  b.add("high_loss", &high_loss, "DCO: DQN regression loss, huber (delta 1) or mse", {"huber", "mse"});
  b.add("epsilon_start", &epsilon_start, "DCO: epsilon of the epsilon-greedy choice of option at step 0", 0.0,
        1.0);
  b.add("epsilon_end", &epsilon_end, "DCO: epsilon after epsilon_steps", 0.0, 1.0);
  b.add("epsilon_steps", &epsilon_steps, "DCO: env steps of the linear epsilon decay", 1, kSteps);
  b.set_prefix("");
}

}  // namespace lesson::baselines
