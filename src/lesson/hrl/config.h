// Every hyperparameter of a hierarchical run, in one struct per component, bound to
// "section.key" options (TOML presets, --set overrides, the resolved config.toml).
// Defaults are the reference implementation's Ant Maze values (algorithm.md 3).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string_view>
#include <utility>
#include <string>
#include <vector>

#include "lesson/envs/registry.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/sac.h"
#include "lesson/subgoal/slowness.h"
#include "lesson/util/method_section.h"
#include "lesson/util/options.h"

namespace lesson::hrl {

// The SAC keys of a level (high.*, flat.*, dco.option_*), each help line led by `who`.
void bind_sac(OptionBinder& binder, rl::SacConfig& sac, const std::string& who);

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
  MethodSections sections;  // the methods' own (flat.*, emi.*, nor.*, dco.*, hess.*), by prefix
  EvalSection eval;

  // methods: the names phi.method accepts; sections: every method section there is (both from
  // exp/methods.h: exp::bind_config passes them), bound after phi.* in their order.
  void bind(OptionBinder& binder, const std::vector<std::string>& methods, std::span<const SectionType> sections);

  // A method's section, of type T (a MethodSection with T::kPrefix): the bound one, or T's
  // defaults where this config was never bound (a config built in code).
  template <class T>
  T& section() {
    return sections.get<T>();
  }
  template <class T>
  const T& section() const {
    return sections.find<T>();
  }
  // Cross-field checks that a single key's range cannot express; throws ConfigError.
  void validate(int episode_length) const;
};

}  // namespace lesson::hrl
