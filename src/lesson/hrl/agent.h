// What a method is to the harness (docs/design.md): an Agent trains episode by episode on
// its run's envs, is evaluated by one shared protocol (algorithm.md 2.8, baselines.md 0.3)
// and lists its whole state for checkpoints. exp::train_run, sweeps, `lesson eval` and the
// benchmark see only this interface; the hierarchical Trainer (trainer.h) is one Agent, flat SAC
// (baselines/flat_sac.h) another. A new method is a new Agent, or a new subgoal space for the
// Trainer, plus one line in exp/methods.cc.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "lesson/envs/goal_env.h"
#include "lesson/hrl/config.h"
#include "lesson/io/record.h"
#include "lesson/rl/state.h"

namespace lesson::concurrency {
class Worker;
}
namespace lesson::io {
class Archive;
}
namespace lesson::subgoal {
class Space;
}

namespace lesson::hrl {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One progress.csv row: the episode and env step counters, then the named scalars that the
// method's parts write (io/record.h), in the agent's log_columns(). shared_log_columns() lists
// what each of the columns every method has means.
struct EpisodeStats : io::Record {
  using io::Record::Record;
  long episode = 0;    // index of the episode just trained (0-based)
  long env_steps = 0;  // after it
};

// The columns of every method's progress.csv (their names are those of runs logged before the
// record existed, so old runs plot beside new ones). A hierarchical method fills them all; a
// flat one reports its one learner in the low_* columns and leaves the rest at their fallback.
const io::LogColumns& shared_log_columns();

struct EvalStats {
  long episode = 0, env_steps = 0;
  double hard_success = 0, random_success = 0;
  // Mean distance to the goal where the rollouts ended (x, y; x, y, z in Fall).
  double hard_final_distance = kNaN, random_final_distance = kNaN;
};

// Timing of the loop's parts, for `lesson bench train` (wall-clock, not checkpointed). A flat
// method times its updates as low_update.
struct LoopTimers {
  double env = 0, act = 0, phi_encode = 0, phi_update = 0, high_update = 0, low_update = 0;
  double stepping = 0;  // wall time of the episodes' step loops (all but end-of-episode updates)
  long phi_updates = 0, high_updates = 0, low_updates = 0, steps = 0;
};

using LoopClock = std::chrono::steady_clock;
inline double seconds_since(LoopClock::time_point t0) {
  return std::chrono::duration<double>(LoopClock::now() - t0).count();
}

// Each state of an evaluation rollout (RolloutStep of Agent::rollout). Flat methods have no
// latent, delta or subgoal: those are empty.
struct RolloutStep {
  int t;
  bool decision;  // a high-level decision was taken at this state
  const std::vector<float>& observation;
  const std::vector<float>& position;  // the env's achieved goal: true x, y (z)
  const std::vector<float>& latent;    // phi(s_t)
  const std::vector<float>& delta;     // the current segment's high-level action
  const std::vector<float>& subgoal;   // and its absolute subgoal
};

// Independent RNG streams from one run seed (stream 1: initial weights, 2: exploration, 3:
// replay sampling, 4: the SAC draws, 5: the separate random-goal env, 6: an exploration
// bonus's draws).
uint64_t stream_seed(uint64_t seed, uint64_t stream);
// ||achieved - desired||, where the two are comparable (mazes); NaN otherwise (NChain).
double goal_distance(const envs::Obs& obs);

class Agent {
 public:
  virtual ~Agent();

  // The method's name (phi.method), as in summary.json and sweeps.
  const std::string& method() const { return config_.phi.method; }

  // The columns of the method's progress.csv rows after episode and env_steps: the shared ones,
  // then the method's own (own_log_columns()).
  const std::shared_ptr<const io::LogColumns>& log_columns() const;

  // One training episode with its updates, in the one skeleton every method shares: the env's
  // reset (timed as env), the method's steps (collect), their wall time (timers().stepping), the
  // method's end-of-episode work (end_episode), then finish_episode. collect_only: the same
  // collection without any learning (benchmarks pre-fill their buffers this way).
  EpisodeStats train_episode(bool collect_only = false);
  // Whether an evaluation is due after the episode just trained (every eval.interval episodes).
  bool evaluation_due() const;
  // The shared protocol: eval.episodes deterministic rollouts on the hard goal and as many on
  // random goals (Quirk A25: on the training env unless eval.random_on_train_env = false).
  EvalStats evaluate();
  struct Evaluation {
    double success = 0;            // fraction of rollouts that succeeded
    double final_distance = kNaN;  // mean distance to the goal where they ended (mazes)
  };
  Evaluation evaluate_success(envs::GoalEnv& env, int episodes);
  // The deterministic policy that evaluation runs, one step at a time: evaluation rollouts,
  // `lesson viz` and the Python bindings' policy all act through it, so they agree bit for
  // bit. It refers to the agent's networks and must not outlive the agent; it acts without
  // consuming any of the run's random streams.
  class Policy {
   public:
    virtual ~Policy() = default;
    // A new episode: the next act() starts with a high-level decision.
    virtual void reset() = 0;
    // The action at obs, the next state of the episode since reset(); returns whether a
    // high-level decision was taken at it.
    virtual bool act(const envs::Obs& obs, std::span<float> action) = 0;
    // For the record of a rollout: phi(obs), and the current segment's delta and subgoal
    // (all empty for flat methods).
    virtual void latent(const envs::Obs& obs, std::vector<float>& out) const { out.clear(); }
    virtual const std::vector<float>& delta() const;
    virtual const std::vector<float>& subgoal() const;
  };
  virtual std::unique_ptr<Policy> greedy_policy() = 0;
  // One deterministic rollout as evaluation runs it: it ends at the env's done (success, in
  // mazes) or the time limit, and its success is that last step's. on_step sees every state,
  // the final one included.
  bool rollout(envs::GoalEnv& env, const std::function<void(const RolloutStep&)>& on_step);

  bool finished() const { return env_steps_ >= config_.run.total_steps; }
  long episode() const { return episode_; }  // episodes trained so far
  long env_steps() const { return env_steps_; }
  const TrainConfig& config() const { return config_; }
  envs::GoalEnv& train_env() { return *train_env_; }
  envs::GoalEnv& test_env() { return *test_env_; }
  // Where the protocol's random-goal rollouts run: the training env (Quirk A25) or its own.
  envs::GoalEnv& random_goal_env() { return random_env_ ? *random_env_ : *train_env_; }
  LoopTimers& timers() { return timers_; }
  // Whether the updates share a second thread (run.learner_threads = 2, or auto on a machine
  // with a second core free for it: concurrency/machine.h).
  bool has_worker() const { return worker_ != nullptr; }
  // Episodes to collect before the updates run at their steady-state size (benchmarks).
  virtual int warmup_episodes() const = 0;
  // Floating-point operations of the updates that timers() counted, for GFLOP/s accounting.
  virtual double update_flops() const = 0;

  // The whole run, one list for both directions (rl/state.h); the parts name their own entries.
  virtual void state(rl::StateIo& io) = 0;
  // for_export: what the agent needs to act and be measured (rl::StateIo::exporting).
  void save(io::Archive& ar, bool for_export = false);
  void load(const io::Archive& ar);
  // Transfer (Fig. 6): what the method carries to a new task from another run's checkpoint.
  // Methods without a transferable part refuse.
  virtual void load_transfer(const io::Archive& ar, bool with_low_critic = true);
  // The learned parts that can be taken one at a time from another checkpoint of a run of the
  // same configuration (`lesson eval --take`, `--swap`): for the Trainer phi, low and high.
  // load_part replaces that part's networks and optimizer state and nothing else.
  virtual std::vector<std::string> parts() const { return {}; }
  // The method's learned state representation, where it has one (LESSON's phi, NOR's f, EMI's
  // state embedding): what `lesson slowness` measures (Table 1). Null for flat SAC.
  virtual const subgoal::Space* representation() const { return nullptr; }
  virtual void load_part(const io::Archive& ar, const std::string& part);

 protected:
  // Makes the run's envs (training, hard-goal evaluation and, where asked, a separate
  // random-goal one) and seeds them from the run seed, as the reference seeds both (environments.md 10).
  explicit Agent(TrainConfig config);
  // The episode's env steps, and the updates taken beside them, from the reset observation
  // `first` until the episode ends (success or the time limit).
  virtual void collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) = 0;
  // After the steps: the method's end-of-episode updates (the Trainer's burst of low-level updates).
  virtual void end_episode(EpisodeStats& stats, bool collect_only) {}
  // The columns a method logs beyond the shared ones (HESS's count_prob, ...).
  virtual io::LogColumns own_log_columns() const { return {}; }
  // A row for the episode about to be trained, every column at its fallback.
  EpisodeStats episode_stats() const;
  // Called by evaluate() with its result (the Trainer's early stopping).
  virtual void after_evaluation(const EvalStats&) {}
  // The envs' part of the state: their RNG streams and the training env's extra state.
  void env_state(rl::StateIo& io);
  // The end of every training episode, for each method alike: the distance to the goal where it
  // ended, NChain's coverage so far, the episode counted and the env steps after it.
  void finish_episode(EpisodeStats& stats);
  // Every method's part of its state: the episode and env step counters (then the method's own
  // `extra` integers) as one entry `name`, each count range-checked on load; the streams
  // init, explore and replay; the envs' (env_state).
  template <class... T>
  void run_state(rl::StateIo& io, const std::string& name, T&... extra) {
    io.counters(name, episode_, env_steps_, extra...);
    constexpr int64_t kMany = int64_t{1} << 50;
    io.check_range(name, "the episode count", episode_, 0, kMany);
    io.check_range(name, "the env step count", env_steps_, 0, kMany);
    io.rng("rng.init", init_rng_);
    io.rng("rng.explore", explore_rng_);
    io.rng("rng.replay", replay_rng_);
    env_state(io);
  }

  TrainConfig config_;
  std::unique_ptr<envs::GoalEnv> train_env_, test_env_, random_env_;
  long episode_ = 0, env_steps_ = 0;
  LoopTimers timers_;
  // The streams every method draws from (stream_seed 1-3): initial weights, exploration noise,
  // replay sampling. A method's further streams are its own (4: its learners' draws, 6: ...).
  Rng init_rng_, explore_rng_, replay_rng_;
  std::unique_ptr<concurrency::Worker> worker_;  // the second learner thread, or none

 private:
  mutable std::shared_ptr<const io::LogColumns> log_columns_;  // made at the first call
};

}  // namespace lesson::hrl
