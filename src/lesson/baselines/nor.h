// NOR (`--method nor`; baselines.md 3, the minimal faithful version of 3.7): efficient-hrl's
// hierarchy with NOR's learned subgoal space, in the LESSON envs.
//
// Every c env steps the high level (TD3 on s + G) picks g in [-range, range]^2, a goal relative
// to z = f(s) (nor_repr.h). Between decisions the low level's context is carried as
// g_t+1 = g_t + f(s_t) - f(s_t+1), with f as it was at collection, so the absolute target
// f(s_decision) + g stays put; the first step of an episode acts on a zero context and the
// first meta action takes over from the second step (baselines.md 3.4). The low level (TD3 on s + g)
// learns from -sqrt(||f(s') - f(s) - g||^2 + 1e-10), recomputed with the current f at each
// update; its transitions never end (gamma on every step). The high level learns from the
// period's summed env reward, done at success, with the period's goal relabelled by the
// off-policy correction. Per env step after the initial episodes: one low-level update and one
// representation update (on two threads with run.learner_threads = 2: neither reads what the
// other writes, so the run is the same bit for bit); every high_update_every steps one
// high-level update, after both, whose off-policy correction scores half its candidates on each
// thread.
#pragma once

#include <memory>
#include <vector>

#include "lesson/baselines/nor_config.h"
#include "lesson/util/memory_estimate.h"
#include "lesson/baselines/nor_repr.h"
#include "lesson/concurrency/worker.h"
#include "lesson/hrl/agent.h"
#include "lesson/rl/replay.h"
#include "lesson/rl/td3.h"
#include "lesson/subgoal/space.h"

namespace lesson::baselines {

// NOR's meta-transitions: start state, task goal, meta action, summed reward, end state, mask,
// length, and the period's c states and actions (zero past its length).
class MetaReplay {
 public:
  MetaReplay(int capacity, int obs_dim, int goal_dim, int act_dim, int c, int k);
  struct Period {
    std::vector<float> start, goal, meta_action, end, states, actions;
    float reward = 0, mask = 1;
    int length = 0;
  };
  void push(const Period& p);
  int size() const { return rows_.size(); }
  // n distinct meta-transitions: the representation's view of them into batch, and the high
  // level's (x = s + G, g, R, x' = s_end + G, mask) into high.
  void sample(int n, Rng& rng, MetaBatch& batch, rl::TransitionReplay::Batch& high,
              std::vector<float>& meta_actions) const;
  void state(rl::StateIo& io) { rows_.state(io); }

 private:
  int obs_dim_, goal_dim_, act_dim_, c_, z_dim_;
  rl::RowRing rows_;
};

class Nor final : public hrl::Agent {
 public:
  static MemoryEstimate memory_estimate(const hrl::TrainConfig& config, const envs::EnvSpec& env);
  explicit Nor(hrl::TrainConfig config);
  ~Nor() override;

  std::unique_ptr<Policy> greedy_policy() override;
  int warmup_episodes() const override;
  double update_flops() const override;
  void state(rl::StateIo& io) override;

  NorRepresentation& representation() { return repr_; }
  const subgoal::Space* representation() const override { return space_.get(); }
  rl::Td3& low() { return low_; }
  rl::Td3& high() { return high_; }
  const rl::TransitionReplay& low_replay() const { return low_replay_; }
  const MetaReplay& meta_replay() const { return meta_replay_; }
  int c() const { return c_; }

  // The low level's reward of n stored transitions (x = s + g, x' = s' + g') with the current f.
  void low_rewards(const std::vector<float>& x, const std::vector<float>& next_x, int n, std::vector<float>& out) const;
  // The off-policy correction (baselines.md 3.4): for each of n sampled periods, the candidate goal (drawn
  // around f(s_end) - f(s_start), that mean, or the original) under which the current low-level
  // actor best reproduces the period's actions; written over meta_actions.
  void correct_goals(const MetaBatch& batch, std::vector<float>& meta_actions, Rng& rng) const;
  // One step of the carried context: g + f(s) - f(s').
  static void carry(std::span<float> g, std::span<const float> z, std::span<const float> z_next);

 private:
  friend class NorPolicy;
  class EpisodeRun;  // one training episode (nor.cc)
  void collect(const envs::Obs& first, hrl::EpisodeStats& stats, bool collect_only) override;
  void low_input(std::span<const float> s, std::span<const float> g, std::vector<float>& x) const;
  void high_input(const envs::Obs& obs, std::vector<float>& x) const;
  void meta_action(std::span<const float> x, bool explore, std::span<float> g);
  void update(hrl::EpisodeStats& stats, bool high_due);

  int obs_dim_, goal_dim_, act_dim_, c_, z_dim_;  // k: the dimension of z = f(s)
  double action_max_;
  Rng learn_rng_, repr_rng_;  // streams 4 (TD3's draws) and 6 (the representation's)
  NorRepresentation repr_;
  rl::Td3 low_, high_;
  rl::TransitionReplay low_replay_;
  MetaReplay meta_replay_;
  // Scratch.
  rl::TransitionReplay::Batch low_batch_, high_batch_;
  MetaBatch meta_batch_;
  std::vector<float> meta_actions_;
  std::unique_ptr<subgoal::Space> space_;  // f as a subgoal::Space, for `lesson slowness`
  int low_actor_steps_ = 0, high_actor_steps_ = 0;  // actor steps this episode (for the loss means)
  std::vector<double> last_actor_losses_{hrl::kNaN, hrl::kNaN};  // low, high: the last logged
};

}  // namespace lesson::baselines
