// Every hyperparameter of a hierarchical run, in one struct per component, bound to
// "section.key" options (TOML presets, --set overrides, the resolved config.toml).
// Defaults are the reference implementation's Ant Maze values (algorithm.md 3).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "lesson/envs/registry.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/sac.h"
#include "lesson/rl/td3.h"
#include "lesson/subgoal/hess.h"
#include "lesson/subgoal/slowness.h"
#include "lesson/util/options.h"

namespace lesson::hrl {

struct RunSection {
  std::string env = "ant-maze";
  uint64_t seed = 125;
  long total_steps = 10'000'000;  // training stops at the first episode end at or past this
  int threads = 1;                // math threads (LibTorch and OpenBLAS)
  bool onednn = true;             // GEMMs on oneDNN (same mathematics, about 2x faster here)
  bool raw_passes = true;         // hand-written forward/backward passes (false: LibTorch autograd)
  int learner_threads = 0;        // 2: independent halves of the work on a second thread (same bits); 0: auto
};

struct HighSection {
  int c = 20;                // high-level decision interval
  double abs_range = 10.0;   // delta bound in phi space
  int random_episodes = 300;  // uniformly random deltas before the policy acts
  double subgoal_clip = 200.0;  // absolute subgoal clip (SUBGOAL_RANGE)
  int batch = 128;
  int buffer_size = 1'000'000;
  // Quirk A8: clamp the target to [-T, 0] (the reference does so for "sparse" envs: NChain).
  bool clamp_target = false;
  // The presets turn on the reference's two critic steps (high.separate_critic_steps, Quirk A4);
  // the struct keeps the joint step so that a run whose config.toml predates the key resumes
  // as it ran.
  rl::SacConfig sac;
};

struct LowSection {
  std::string algo = "ddpg";  // ddpg: the reference's learner; sac: the paper's Appendix B
  rl::DdpgConfig ddpg;
  rl::SacConfig sac{.hidden = {256, 256}, .lr = 2e-4};
  // sac: act in [-1, 1]^n, times the action bound at the env, as flat.unit_actions (the Ant's
  // +-16 in the critic's input made it diverge: docs/results.md).
  bool sac_unit_actions = true;
  int updates_per_episode = 200;  // burst after each episode (reference)
  bool update_every_step = false;  // paper: one update per env step during collection
  int batch = 128;
  double reward_coeff = 0.1;    // r = -coeff * ||phi(s') - g||
  double done_distance = 0.1;   // terminal when ||phi(s') - g|| <= this
  bool fresh_phi = false;       // recompute phi(s') and the subgoal with the current phi (Quirk A1)
  double noise_eps = 0.2;       // Gaussian exploration, in units of a_max
  double random_eps = 0.2;      // probability of a uniform random action
  int lr_decay_every = 3000;    // episodes; lr halves each time (0: never)
  int target_update_period = 3;  // soft update after every n-th update
  int buffer_episodes = 0;       // 0: floor(1e6 / T)
};

struct PhiSection {
  std::string method = "lesson";  // one of hrl/methods.cc
  subgoal::SlownessConfig slowness;
  int start_episode = 10;    // phi updates once episode > this
  long freeze_at_step = 0;   // stop phi updates at this env step (0: never; Fig. 9)
};

// Flat SAC (phi.method = sac; baselines.md 1): one SAC over s + G acting in the env, on the
// env's reward, done (mask 0) at success only.
struct FlatSection {
  rl::SacConfig sac{.hidden = {256, 256}, .lr = 3e-4};
  int batch = 128;
  int buffer_size = 1'000'000;
  long random_steps = 10'000;  // uniformly random actions before the policy acts [ASSUMPTION]
  int updates_per_step = 1;    // updates once the buffer holds more than a batch
  // The SAC acts in [-1, 1]^n, and the env gets action_max times that (the critic sees unit
  // actions; the entropy is the unit box's). false: the policy's scale is the actuator bound,
  // as LESSON's SAC levels run; on the Ant (+-16) the critic then diverges (docs/results.md).
  bool unit_actions = true;
};

// EMI on flat SAC (`--method emi`, baselines.md 5.4; the MuJoCo example's weights, 5.5).
struct EmiSection {
  int dim = 2;  // d of phi(s) and psi(a)
  std::vector<int> phi_hidden{64, 32}, psi_hidden{64}, error_hidden{256}, critic_hidden{64, 64};
  double lr = 1e-3;
  int batch = 512;            // embedding minibatch, one update per env step
  double error_weight = 1e4;  // lambda_e on E||e(s, a)||^2
  double action_mi_weight = 5e-2, obs_mi_weight = 5e-2;  // lambda_a, lambda_o
  double kl_weight = 0.1;                                // lambda_kl on psi's Gaussian prior
  std::string reward = "residual";  // residual (prediction error) or diversity [AMBIGUOUS 5.2]
  double eta = 0.1;                 // r = r_env + eta * r_int / running std(r_int) [ASSUMPTION]
  double diversity_sigma = 5.0;     // the kernel width of the diversity reward
  int diversity_pool = 1024;        // states drawn from the replay for its kbar [ASSUMPTION]
};

// NOR (phi.method = nor; baselines.md 3, its minimal faithful version 3.7): efficient-hrl's
// hierarchy over the LESSON envs. Two TD3 levels; the high level picks a goal g in a learned 2-d
// space z = f(s) every c steps, relative to f(s) and carried as g + f(s_t) - f(s_t+1); the low
// level is rewarded -||f(s') - f(s) - g|| with the current f.
struct NorSection {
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
};

// Online DCO (phi.method = dco; baselines.md 4.5, our layout): the primitive option o0 (the
// flat learner, flat.* keys) and num_options covering options, each a task-agnostic SAC on s
// that descends a frozen eigenfunction f_i, under a DQN over the applicable options on s + G.
// Every value below baselines.md 4.5 leaves open is marked [ASSUMPTION] in baselines/dco.h.
struct DcoSection {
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
};

struct EvalSection {
  int interval = 50;  // episodes
  int episodes = 10;
  bool random_on_train_env = true;  // Quirk A25: the random-goal evaluation uses the training env
  bool early_stop = false;
  int early_stop_window = 5;         // the last n hard-goal evaluations ...
  double early_stop_success = 0.9;   // ... average at least this: freeze (algorithm.md 2.9)
  int early_stop_episode = 0;  // 0: never by time
  bool keep_all_checkpoints = false;
  // phi's weights alone at every evaluation, checkpoints/phi-step-N.ckpt (for `lesson stability`).
  bool phi_snapshots = false;
  // Diagnostics only: an interval "reaches" its subgoal when it ends within this of it in phi
  // space (progress.csv subgoal_reach).
  double reach_distance = 1.0;
};

struct TrainConfig {
  RunSection run;
  envs::EnvOptions env;
  HighSection high;
  LowSection low;
  PhiSection phi;
  FlatSection flat;
  EmiSection emi;
  NorSection nor;
  DcoSection dco;
  subgoal::hess::HessConfig hess;  // phi.method = hess (subgoal/hess.h)
  EvalSection eval;

  // methods: the names phi.method accepts (exp::method_names(): the hierarchical ones of
  // methods.h and the baselines).
  void bind(OptionBinder& binder, const std::vector<std::string>& methods);
  // Keys whose values are strings (quoted in TOML).
  static std::vector<std::string> string_keys();
  // Cross-field checks that a single key's range cannot express; throws ConfigError.
  void validate(int episode_length) const;
};

}  // namespace lesson::hrl
