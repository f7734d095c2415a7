// Flat goal-conditioned SAC (baselines.md 1; `--method sac`): the paper's base learner without
// a hierarchy. One SAC over x = s ⊕ G acts in the env with its actuator bound as the action
// scale, learns from the env's reward with done (mask 0) at success only (time-limit ends are
// not terminal), takes flat.updates_per_step updates per env step once its buffer holds more
// than a batch, and acts uniformly at random for its first flat.random_steps env steps. Each
// step runs as the reference SAC code orders it: act, update, env step, store.
//
// With an exploration bonus (emi.h; `--method emi`), each update's batch gets the bonus added to
// its rewards first, and the bonus's model takes one update per env step after the SAC updates,
// once the buffer holds its batch.
#pragma once

#include <memory>
#include <vector>

#include "lesson/util/memory_estimate.h"
#include "lesson/baselines/emi.h"
#include "lesson/baselines/flat_sac_config.h"
#include "lesson/concurrency/worker.h"
#include "lesson/hrl/agent.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/sac.h"

namespace lesson::baselines {

// The flat learner itself, shared by FlatSac and DCO's primitive option (dco.h): the SAC over
// x = s ⊕ G, its replay of env transitions, its exploration rule and its update schedule. The
// agent around it owns the RNG streams, the env loop and the worker.
class FlatLearner {
 public:
  FlatLearner(int obs_dim, int goal_dim, int act_dim, double action_max, const hrl::TrainConfig& config,
              Rng& init_rng);

  // x = s ⊕ G.
  void input(const envs::Obs& obs, std::vector<float>& x) const;
  // Episodes of max_episode_steps to collect before an update can draw a whole batch, and two more.
  int warmup_episodes(int max_episode_steps) const { return config_.batch / max_episode_steps + 2; }
  // The learner's actions (the SAC's, the replay's, a bonus's) lie in [-scale(), scale()]:
  // 1 with flat.unit_actions, else the env's action_max. to_env() turns one into the env's.
  double scale() const { return scale_; }
  void to_env(std::span<float> action) const;
  // The exploring action at x: uniform in the learner's box for the first flat.random_steps env
  // steps, a SAC draw after.
  void explore(std::span<const float> x, long env_steps, std::span<float> action, Rng& explore_rng, Rng& sac_rng) const;
  // flat.updates_per_step updates once the replay holds more than a batch, a bonus reshaping
  // each batch's rewards first; their losses into stats's low_* columns and timers.
  void update(hrl::EpisodeStats& stats, hrl::LoopTimers& timers, Rng& replay_rng, Rng& sac_rng,
              concurrency::Worker* worker, Bonus* bonus = nullptr, Rng* bonus_rng = nullptr);
  // One env step with the learner's action at x, as FlatSac takes it: the step (timed) with
  // to_env(action), its transition stored (the learner's action in the env's replay form, Quirk
  // E2; mask 0 at a success that ends the episode), its reward and success into stats;
  // next_x = s' ⊕ G. The caller counts the step.
  struct Stepped {
    envs::Step step;
    bool done = false;  // a success that ends the episode
  };
  Stepped step(envs::GoalEnv& env, std::span<const float> x, std::span<const float> action,
               std::vector<float>& next_x, hrl::EpisodeStats& stats, hrl::LoopTimers& timers);
  // flat.* (the networks and optimizers) and flat_replay.*.
  void state(rl::StateIo& io);

  rl::Sac& sac() { return sac_; }
  const rl::Sac& sac() const { return sac_; }
  rl::TransitionReplay& replay() { return replay_; }
  const rl::TransitionReplay& replay() const { return replay_; }

 private:
  FlatConfig config_;
  int obs_dim_;
  double scale_;
  double to_env_;  // env action = to_env_ * the SAC's (action_max / scale_)
  rl::Sac sac_;
  rl::TransitionReplay replay_;
  rl::TransitionReplay::Batch sampled_;
  std::vector<float> replay_action_, env_action_;
};


class FlatSac final : public hrl::Agent {
 public:
  // Its policy, Q networks and replay (an exploration bonus adds its own: Emi::memory_estimate).
  static MemoryEstimate memory_estimate(const hrl::TrainConfig& config, const envs::EnvSpec& env);
  // An exploration bonus's maker (EMI's: make_emi), or none for plain flat SAC.
  using BonusMaker = std::unique_ptr<Bonus> (*)(const hrl::TrainConfig& config, int obs_dim, int act_dim,
                                                double action_max, Rng& init_rng);
  explicit FlatSac(hrl::TrainConfig config, BonusMaker bonus = nullptr);
  ~FlatSac() override;

  // The greedy policy: the SAC mean, squashed and scaled to the env's action bound, at s + G.
  std::unique_ptr<Policy> greedy_policy() override;
  void greedy_action(const envs::Obs& obs, std::vector<float>& x, std::span<float> action);
  int warmup_episodes() const override;
  double update_flops() const override;
  // flat.* (its networks and optimizers), flat_replay.*, the counters, RNGs and envs; a
  // bonus's model under bonus.*.
  void state(rl::StateIo& io) override;

  rl::Sac& sac() { return flat_.sac(); }
  Bonus* bonus() { return bonus_.get(); }
  const subgoal::Space* representation() const override { return bonus_ ? bonus_->representation() : nullptr; }
  const rl::TransitionReplay& replay() const { return flat_.replay(); }

 private:
  void collect(const envs::Obs& first, hrl::EpisodeStats& stats, bool collect_only) override;

  int obs_dim_, goal_dim_, act_dim_;
  double action_max_;
  Rng sac_rng_, bonus_rng_;  // streams 4 and 6
  FlatLearner flat_;
  std::unique_ptr<Bonus> bonus_;  // none for plain SAC
  std::vector<float> x_, next_x_, action_;
};

}  // namespace lesson::baselines
