// Online DCO (`--method dco`; Jinnai et al., ICLR 2020; baselines.md 4, the layout of 4.5,
// which is ours: LESSON's train_covering.py is unreleased).
//
// Options O = {o0, o1..on}. o0, the primitive option, is the flat learner of FlatSac (SAC on
// s + G with the env reward, done at success only, flat.* keys, its replay and its schedule:
// flat.updates_per_step updates per env step, flat.random_steps uniform actions first); chosen,
// it acts for one step. Covering option i is a SAC on s alone (task-agnostic) rewarded
// r_i = f_i(s) - f_i(s') (+ r_env with dco.add_env_reward, the code form), trained off-policy on
// the shared replay with the rewards computed per sampled batch by the frozen f_i. It runs until
// f_i(s) < lower_i (its termination set) or for dco.max_option_steps = 50 steps, and may start
// anywhere outside that set (init_all). f_i (dco_eigenfunction.h) is trained once, when option
// i is created, on the dco.f_window = 100k most recent transitions (1000 minibatches of 128,
// Adam 1e-3, beta = 2, delta = 0.05, an independent s~ drawn from the same window), then frozen;
// lower_i / upper_i are the 10th / 90th percentiles of f_i over the 10k most recent states.
// Option i is created once
// first_option_steps + (i - 1) option_every_steps env steps have run (50k, then every 250k; at
// most dco.num_options = 4).
//
// The policy over options is a DQN on s + G (256-256 ReLU, one output per option) choosing
// epsilon-greedily among the applicable options (o0 always; a created covering option outside
// its termination set), epsilon linear from 1.0 to 0.1 over the first 1M env steps. It learns
// from option-level transitions (s_start, G, o, R = sum_i gamma^i r_env, s_end, n, done) in
// their own buffer, with the SMDP target y = R + gamma^n (1 - done) max_{o' applicable at
// s_end} Q_target(s_end + G, o'), a Huber loss (delta 1; dco.high_loss = mse for the squared
// error), Adam 1e-4 and a Polyak target (tau = 0.005 per update). An option still running at an
// episode's end (done or time limit) ends with it; a time-limit end is not terminal.
//
// [ASSUMPTION]s beyond baselines.md 4.5, each a dco.* key:
// * The eigenfunction loss (dco.f_loss). baselines.md 4.2's paper form is minimised by a constant f
//   (dco_eigenfunction.h; its f collapses to +-sqrt(delta / 2) on a chain, tests/dco_test.cc),
//   which makes every option's termination set noise and its reward zero. The default is Wu et
//   al.'s objective for (1, f), the same smoothness and (f^2 - delta)(f~^2 - delta) with the
//   cross term 2 f f~ instead of f^2 f~^2, whose minimiser is the Fiedler vector. paper and code
//   (Jinnai's semi-gradient form) remain for comparison.
// * Update cadence. One DQN update per env step (high_update_every = 1) once its buffer holds
//   a batch: an update is one 256-256 forward-backward, a small fraction of a SAC update, and
//   the buffer grows by at most one row per step. Each created covering option takes one SAC
//   update every option_update_every = 4 env steps (batch 128), so four options add one SAC
//   update per env step: the run costs about twice flat SAC's, not five times (the code trains
//   all options together every 32 steps, on a 512-step buffer). A new option first takes
//   option_initial_updates = 1000 updates at its creation (the code trains a new option's
//   policy once on its whole buffer), so it does not start as a random policy.
// * A covering option's SAC target does not bootstrap past its termination set (mask 0 where
//   f_i(s') < lower_i; option_done_at_termination): its value is then what the option earns
//   before it ends. The env's success mask is not used: the option does not see the goal.
// * The covering options' SAC: the flat learner's settings (256-256, lr 3e-4, alpha 0.2, gamma
//   0.99; dco.option_* keys), stochastic actions while training, the mean while evaluating.
// * The DQN: nn.Linear's default initialisation, gamma 0.99 per env step, batch 128, 200k
//   option-level transitions.
// * Percentiles: the value at index floor(q n) of the sorted f values.
// RNG streams (hrl::stream_seed): 1 the initial weights (all options' networks are made at the
// start, so creating one draws nothing), 2 exploration (uniform actions, epsilon-greedy draws),
// 3 replay sampling (every buffer, and the f_i minibatches), 4 the SACs' draws. No new stream.
//
// progress.csv: o0's SAC losses are the low_* columns; the DQN's Huber loss high_critic_loss, its
// mean Q(s, o) of the batch high_q, and -mean max_{o applicable} Q(s, o) high_policy_loss (the
// greedy policy's SAC-style loss with alpha = 0); phi_loss, phi_slowness (smoothness) and
// phi_push (repulsion) the new f's terms over its last tenth of training, in the episode that
// made an option (phi_updates its minibatches); subgoal_reach the fraction of the episode's
// covering-option runs that ended in their termination set rather than at the cap or the
// episode's end.
//
// Checkpoints fall between episodes, where no option is running: the state is the networks,
// optimizers, buffers, thresholds, counters and streams (state()). The created f_i are the
// method's representation (`lesson slowness`); none before the first option exists.
#pragma once

#include <torch/types.h>

#include <memory>
#include <span>
#include <vector>

#include "lesson/util/memory_estimate.h"
#include "lesson/baselines/dco_eigenfunction.h"
#include "lesson/baselines/dco_config.h"
#include "lesson/baselines/flat_sac.h"
#include "lesson/hrl/agent.h"
#include "lesson/rl/dqn.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/sac.h"
#include "lesson/subgoal/space.h"

namespace lesson::baselines {

// The SMDP target of n option-level transitions (baselines.md 4.4-4.5), all [n] but q_next and
// applicable [n, options]:
//   y = reward + mask * gamma^steps * max_{o : applicable[., o]} q_next[., o]
// Every row needs one applicable option (o0 always is).
torch::Tensor smdp_target(const torch::Tensor& reward, const torch::Tensor& steps, const torch::Tensor& mask,
                          const torch::Tensor& q_next, const torch::Tensor& applicable, double gamma);

// epsilon at env step t: linear from start to end over `steps`, then end.
double option_epsilon(long t, double start, double end, long steps);

// Option-level transitions: s_start, G, option, R, s_end, n, mask (1 - done).
class OptionReplay {
 public:
  OptionReplay(int capacity, int obs_dim, int goal_dim);
  struct Transition {
    std::span<const float> start, goal, end;
    int option = 0, steps = 1;
    float reward = 0, mask = 1;
  };
  void push(const Transition& t);
  int size() const { return rows_.size(); }
  // n distinct transitions: x = s_start + G and x' = s_end + G as [n, obs + goal] rows.
  struct Batch {
    std::vector<float> x, next_x, reward, steps, mask;
    std::vector<int64_t> option;
  };
  void sample(int n, Rng& rng, Batch& out) const;
  void state(rl::StateIo& io) { rows_.state(io); }

 private:
  int obs_dim_, goal_dim_;
  rl::RowRing rows_;
};

class Dco final : public hrl::Agent {
 public:
  // Its options, eigenfunctions and DQN (the primitive flat SAC: FlatSac::memory_estimate).
  static MemoryEstimate memory_estimate(const hrl::TrainConfig& config, const envs::EnvSpec& env);
  explicit Dco(hrl::TrainConfig config);
  ~Dco() override;

  std::unique_ptr<Policy> greedy_policy() override;
  int warmup_episodes() const override;
  double update_flops() const override;
  // flat.*, flat_replay.* (o0 and the shared replay), dco.option<i>.* (f_i, its thresholds and
  // SAC, for the created options), dco.high.* (DQN, target, Adam), dco.option_replay.*, the
  // counters, streams and envs.
  void state(rl::StateIo& io) override;
  const subgoal::Space* representation() const override { return created_ > 0 ? space_.get() : nullptr; }

  int options_created() const { return created_; }
  int num_options() const { return 1 + config_.section<DcoConfig>().num_options; }  // o0 included
  // The env step at which covering option i (1-based) is created.
  long creation_step(int i) const;
  const Eigenfunction& eigenfunction(int i) const { return *covering_[i - 1].f; }
  Eigenfunction& eigenfunction(int i) { return *covering_[i - 1].f; }
  rl::Sac& option_sac(int i) { return *covering_[i - 1].sac; }
  FlatLearner& primitive() { return flat_; }
  const rl::TransitionReplay& replay() const { return flat_.replay(); }
  const OptionReplay& option_replay() const { return option_replay_; }

  // Whether option o may start at state s (o0 always; a covering option once created and
  // outside its termination set).
  bool applicable(int option, std::span<const float> s) const;
  // Whether option o, having run `steps` steps, ends at state s (o0 after one step; a covering
  // option in its termination set or at the cap).
  bool option_ends(int option, int steps, std::span<const float> s) const;
  // The DQN's Q(s + G, .) at x, and its choice among the applicable options at x's state
  // (argmax; with probability epsilon uniform, drawing from rng).
  void q_values(std::span<const float> x, std::vector<float>& out) const;
  int choose(std::span<const float> x, double epsilon, Rng* rng) const;
  // The rewards and masks a covering option learns from on n sampled transitions of the shared
  // replay (rows x = s + G): r = f_i(s) - f_i(s') (+ r_env), mask 0 where f_i(s') < lower_i.
  void option_rewards(int i, const rl::TransitionReplay::Batch& batch, int n, std::vector<float>& states,
                      std::vector<float>& next_states, std::vector<float>& reward, std::vector<float>& mask) const;
  // Creates the next covering option now (the schedule calls it): f trained and frozen,
  // thresholds set, its SAC's initial updates.
  Eigenfunction::Stats create_option();

 private:
  friend class DcoPolicy;
  struct Covering {
    std::unique_ptr<Eigenfunction> f;
    std::unique_ptr<rl::Sac> sac;
  };
  void option_action(int option, std::span<const float> x, bool deterministic, std::span<float> action);
  rl::SacLosses update_option(int i);
  struct HighLosses {
    double loss = 0, q_mean = 0, policy = 0;
  };
  HighLosses update_high();

  class EpisodeRun;  // one training episode (dco.cc)
  void collect(const envs::Obs& first, hrl::EpisodeStats& stats, bool collect_only) override;

  int obs_dim_, goal_dim_, act_dim_, x_dim_;
  double action_max_;
  Rng sac_rng_;  // stream 4: the SAC learners' draws
  FlatLearner flat_;
  std::vector<Covering> covering_;
  int created_ = 0;
  std::unique_ptr<rl::Dqn> q_;  // the policy over options (made after the options, from the init stream)
  OptionReplay option_replay_;
  std::unique_ptr<subgoal::Space> space_;  // the created f_i, for `lesson slowness`
  // Scratch.
  mutable std::vector<float> q_scratch_;
  rl::TransitionReplay::Batch sampled_, option_batch_;
  OptionReplay::Batch high_batch_;
  std::vector<float> x_, next_x_, action_;
  long option_updates_timed_ = 0;  // covering options' SAC updates (for update_flops, like timers_)
};

}  // namespace lesson::baselines
