// The hierarchical training loop of the reference implementation (spec algorithm.md 2.4),
// its evaluation (2.8) and early stopping (2.9). One Trainer = one run's whole state; state()
// lists all of it, so a resumed run continues exactly.
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/hrl/config.h"
#include "lesson/hrl/high_level.h"
#include "lesson/hrl/low_level.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/state.h"
#include "lesson/subgoal/space.h"

namespace lesson::io {
class Archive;
}

namespace lesson::hrl {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct EpisodeStats {
  long episode = 0;    // index of the episode just trained (0-based)
  long env_steps = 0;  // after it
  double phi_loss = kNaN, phi_slowness = kNaN, phi_push = kNaN, phi_hinge_active = kNaN;
  double low_actor_loss = kNaN, low_critic_loss = kNaN, low_q = kNaN;
  double high_critic_loss = kNaN, high_policy_loss = kNaN, high_q = kNaN;
  int phi_updates = 0, low_updates = 0, high_updates = 0;
  double train_success = 0;   // 1 if any step of the episode succeeded
  double final_distance = kNaN;  // distance to the goal at the last step (maze envs)
  double high_reward = 0;     // sum of the episode's env rewards
  double subgoal_distance = kNaN;  // mean over steps of ||phi(s_t+1) - g_t|| (low-level progress)
  double coverage = kNaN;     // NChain only
  // How the two levels meet, per high-level interval (phi as it was during collection):
  double subgoal_reach = kNaN;     // fraction of intervals ending within eval.reach_distance of g
  double subgoal_progress = kNaN;  // mean of 1 - ||phi(s_end) - g|| / ||phi(s_start) - g||
  double delta_norm = kNaN;        // mean ||delta||: how far the high level asks to go
  double phi_norm = kNaN;          // mean ||phi(s_t)||: the size of phi's outputs
  double phi_step = kNaN;          // mean ||phi(s_t+1) - phi(s_t)||: motion per env step in phi
};

struct EvalStats {
  long episode = 0, env_steps = 0;
  double hard_success = 0, random_success = 0;
  // Mean distance to the goal where the rollouts ended (x, y; x, y, z in Fall).
  double hard_final_distance = kNaN, random_final_distance = kNaN;
};

// Timing of the loop's parts, for `lesson bench train` (wall-clock, not checkpointed).
struct LoopTimers {
  double env = 0, act = 0, phi_encode = 0, phi_update = 0, high_update = 0, low_update = 0;
  double stepping = 0;  // wall time of the episodes' step loops (all but end-of-episode updates)
  long phi_updates = 0, high_updates = 0, low_updates = 0, steps = 0;
};

// One run's whole state: the envs, the three parts (the subgoal space, the low level, the high
// level), the episode buffer, the RNG streams and the counters. train_episode is the algorithm;
// schedule.h spreads each interval's steps over the threads.
class Trainer {
 public:
  explicit Trainer(TrainConfig config);
  ~Trainer();

  // One training episode, with its updates, as spec 2.4 steps 1-18. collect_only: the same
  // collection without any learning (benchmarks pre-fill their buffers this way).
  EpisodeStats train_episode(bool collect_only = false);
  // Whether an evaluation is due after the episode just trained (spec 2.4 step 19).
  bool evaluation_due() const;
  // Hard-goal and random-goal success (10 deterministic rollouts each by default), then the
  // early-stopping rule (spec 2.9).
  EvalStats evaluate();
  struct Evaluation {
    double success = 0;                 // fraction of rollouts that succeeded
    double final_distance = kNaN;       // mean distance to the goal where they ended (mazes)
  };
  Evaluation evaluate_success(envs::GoalEnv& env, int episodes);

  // One deterministic rollout as evaluation runs it (spec 2.8); on_step sees every state,
  // the final one included. Returns the rollout's success.
  struct RolloutStep {
    int t;
    bool decision;  // a high-level decision was taken at this state
    const std::vector<float>& observation;
    const std::vector<float>& position;  // the env's achieved goal: true x, y (z)
    const std::vector<float>& latent;    // phi(s_t)
    const std::vector<float>& delta;     // the current segment's high-level action
    const std::vector<float>& subgoal;   // and its absolute subgoal
  };
  bool rollout(envs::GoalEnv& env, const std::function<void(const RolloutStep&)>& on_step);

  bool finished() const { return env_steps_ >= config_.run.total_steps; }
  long episode() const { return episode_; }  // episodes trained so far
  long env_steps() const { return env_steps_; }
  bool low_frozen() const { return low_frozen_; }
  bool phi_frozen() const;
  const TrainConfig& config() const { return config_; }
  envs::GoalEnv& train_env() { return *train_env_; }
  envs::GoalEnv& test_env() { return *test_env_; }
  subgoal::Space& space() { return *space_; }
  LowLevel& low() { return *low_; }
  HighLevel& high() { return *high_; }
  const rl::EpisodeReplay& low_replay() const { return low_replay_; }
  // The second thread, where run.learner_threads = 2 and the machine has a second core.
  bool has_worker() const { return worker_ != nullptr; }
  LoopTimers& timers() { return timers_; }
  // Multiply-adds per update, for GFLOP/s accounting.
  int64_t macs_low_update() const;
  int64_t macs_high_update() const;
  int64_t macs_phi_update() const;

  // The whole run, one list for both directions (rl/state.h); the parts name their own entries.
  void state(rl::StateIo& io);
  void save(io::Archive& ar);
  void load(const io::Archive& ar);
  // Transfer (Fig. 6): phi and the low level from another run; high level stays fresh.
  void load_transfer(const io::Archive& ar, bool with_low_critic = true);

 private:
  class EpisodeRun;  // one training episode's parts (trainer.cc)

  void high_input(const envs::Obs& obs, std::vector<float>& x) const;
  void update_high(EpisodeStats& stats, concurrency::Worker* worker);
  void update_low(EpisodeStats& stats, int index);
  void learn_phi(EpisodeStats& stats);

  TrainConfig config_;
  std::unique_ptr<envs::GoalEnv> train_env_, test_env_, random_env_;
  int obs_dim_, goal_dim_, act_dim_, T_;
  double action_max_;
  Rng init_rng_, explore_rng_, replay_rng_, sac_rng_;
  std::unique_ptr<subgoal::Space> space_;
  int k_;  // subgoal dimension, from the space
  std::unique_ptr<LowLevel> low_;
  std::unique_ptr<HighLevel> high_;
  std::unique_ptr<concurrency::Worker> worker_;  // run.learner_threads = 2
  rl::EpisodeReplay low_replay_;

  long episode_ = 0, env_steps_ = 0;
  long furthest_task_episodes_ = 0;  // Quirk A6 logging: training goals with y >= 8
  bool low_frozen_ = false;
  std::vector<double> hard_success_log_;

  // Per-episode scratch (no allocation per step).
  rl::Episode episode_data_;
  std::vector<float> x_, last_x_, delta_, last_delta_, subgoal_, ag_, ag_next_, action_,
      replay_action_;
  std::vector<double> step_reward_;   // per step of the episode, from the env part
  std::vector<uint8_t> step_success_;
  concurrency::Progress progress_;    // env parts published in the pipelined interval
  LoopTimers timers_;
};

}  // namespace lesson::hrl
