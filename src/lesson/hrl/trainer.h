// The hierarchical training loop of the reference implementation (algorithm.md 2.4),
// its evaluation (2.8) and early stopping (2.9). One Trainer = one run's whole state; state()
// lists all of it, so a resumed run continues exactly.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "lesson/util/memory_estimate.h"
#include "lesson/hrl/agent.h"
#include "lesson/hrl/high_level.h"
#include "lesson/hrl/low_level.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/state.h"
#include "lesson/subgoal/exploration.h"
#include "lesson/subgoal/space.h"

namespace lesson::hrl {

// The hierarchical Agent: the three parts (the subgoal space, the low level, the high level),
// the episode buffer and the SAC levels' stream, over the base's envs, counters, streams and
// second thread. collect and end_episode are the algorithm's episode; schedule.h spreads each
// interval's steps over the threads.
class Trainer final : public Agent {
 public:
  explicit Trainer(TrainConfig config);
  ~Trainer() override;
  // What a run of config will hold (its networks, and its replays as they fill), before any of
  // it is allocated.
  static MemoryEstimate memory_estimate(const TrainConfig& config, const envs::EnvSpec& env);

  // Evaluation's policy (algorithm.md 2.8): the high level's greedy delta every c steps, the low
  // level's greedy action towards phi(s_decision) + delta.
  std::unique_ptr<Policy> greedy_policy() override;
  // Its two halves: at a decision, x = s + G, the greedy delta, phi(s) and the subgoal; at
  // every step, the greedy low-level action towards the subgoal.
  void greedy_subgoal(const envs::Obs& obs, std::vector<float>& x, std::vector<float>& base,
                      std::vector<float>& delta, std::vector<float>& goal);
  void greedy_action(const envs::Obs& obs, std::span<const float> goal, std::span<float> action);

  bool low_frozen() const { return low_frozen_; }
  bool phi_frozen() const;
  subgoal::Space& space() { return *space_; }
  LowLevel& low() { return *low_; }
  HighLevel& high() { return *high_; }
  const rl::EpisodeReplay& low_replay() const { return low_replay_; }
  // Multiply-adds per update, for GFLOP/s accounting.
  int64_t macs_low_update() const;
  int64_t macs_high_update() const;
  int64_t macs_phi_update() const;
  int warmup_episodes() const override;
  double update_flops() const override;

  void state(rl::StateIo& io) override;
  // The space's and the exploration's own columns (HESS: phi_stable, count_prob, ...).
  io::LogColumns own_log_columns() const override;
  // Transfer (Fig. 6): phi and the low level from another run; high level stays fresh.
  void load_transfer(const io::Archive& ar, bool with_low_critic = true) override;
  std::vector<std::string> parts() const override { return {"phi", "low", "high"}; }
  const subgoal::Space* representation() const override { return space_.get(); }
  void load_part(const io::Archive& ar, const std::string& part) override;

 private:
  class EpisodeRun;  // one training episode's parts (trainer.cc)

  // One training episode, with its updates, as algorithm.md 2.4 steps 1-18: the steps, then
  // (end_episode) the stores, the burst of low-level updates and a space's round.
  void collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) override;
  void end_episode(EpisodeStats& stats, bool collect_only) override;

  void high_input(const envs::Obs& obs, std::vector<float>& x) const;
  void update_high(EpisodeStats& stats, concurrency::Worker* worker);
  void update_low(EpisodeStats& stats, int index);
  void learn_phi(EpisodeStats& stats);
  void learn_phi_round(EpisodeStats& stats, long episode);  // a space that learns between episodes
  void record_phi(EpisodeStats& stats, const subgoal::UpdateStats& update);

  // Early stopping (algorithm.md 2.9) on the hard-goal success of the evaluations so far.
  void after_evaluation(const EvalStats& e) override;

  int obs_dim_, goal_dim_, act_dim_, episode_steps_;
  double action_max_;
  Rng sac_rng_;  // stream 4: the SAC levels' draws
  std::unique_ptr<subgoal::Space> space_;
  int subgoal_dim_;  // subgoal dimension, from the space
  std::unique_ptr<LowLevel> low_;
  std::unique_ptr<HighLevel> high_;
  std::unique_ptr<subgoal::Exploration> explore_;  // the method's own subgoals, if any (HESS)
  rl::EpisodeReplay low_replay_;
  std::unique_ptr<EpisodeRun> episode_run_;  // the episode between collect and end_episode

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
};

}  // namespace lesson::hrl
