#include "lesson/hrl/agent.h"

#include <fmt/format.h>

#include "lesson/concurrency/machine.h"
#include "lesson/concurrency/worker.h"
#include "lesson/envs/nchain.h"
#include "lesson/io/archive.h"
#include "lesson/util/distance.h"

namespace lesson::hrl {
namespace {

std::unique_ptr<envs::GoalEnv> make_run_env(const TrainConfig& c, const char* goal_mode) {
  envs::EnvOptions o = c.env;
  o.goal_mode = goal_mode;
  return envs::make_env(c.run.env, o);
}

}  // namespace

uint64_t stream_seed(uint64_t seed, uint64_t stream) { return seed * 1000003ULL + stream; }

double goal_distance(const envs::Obs& obs) {
  if (obs.achieved_goal.size() != obs.desired_goal.size()) return kNaN;
  return l2_distance(obs.achieved_goal, obs.desired_goal);
}

Agent::Agent(TrainConfig config)
    : config_(std::move(config)),
      train_env_(make_run_env(config_, config_.env.goal_mode.c_str())),  // eval: the hard goal in training too
      test_env_(make_run_env(config_, "eval")),
      init_rng_(stream_seed(config_.run.seed, 1)),
      explore_rng_(stream_seed(config_.run.seed, 2)),
      replay_rng_(stream_seed(config_.run.seed, 3)) {
  if (concurrency::resolve_learner_threads(config_.run.learner_threads).threads >= 2)
    worker_ = std::make_unique<concurrency::Worker>();
  train_env_->rng().reseed(config_.run.seed);
  test_env_->rng().reseed(config_.run.seed);
  if (!config_.eval.random_on_train_env) {
    random_env_ = make_run_env(config_, "train");
    random_env_->rng().reseed(stream_seed(config_.run.seed, 5));
  }
}

Agent::~Agent() = default;

const io::LogColumns& shared_log_columns() {
  static const io::LogColumns columns = [] {
    constexpr double kCount = 0;
    return io::LogColumns{
        // A learned representation's loss and its attractive and repulsive terms: LESSON's
        // slowness and margin push, NOR's close and far terms, DCO's smoothness and repulsion,
        // EMI's model loss; the share of triplets whose hinge is active; its updates.
        {"phi_loss"}, {"phi_slowness"}, {"phi_push"}, {"phi_hinge_active"}, {"phi_updates", kCount},
        // Each level's losses and mean Q, averaged over the episode's updates, and their count.
        {"low_actor_loss"}, {"low_critic_loss"}, {"low_q"}, {"low_updates", kCount},
        {"high_critic_loss"}, {"high_policy_loss"}, {"high_q"}, {"high_updates", kCount},
        {"train_success", 0},  // 1 if any step of the episode succeeded
        {"final_distance"},    // distance to the goal at the last step (mazes)
        {"high_reward", 0},    // sum of the episode's env rewards
        {"subgoal_distance"},  // mean over steps of ||phi(s_t+1) - g_t|| (low-level progress)
        {"coverage"},          // NChain only
        // How the two levels meet, per high-level interval (phi as it was during collection):
        {"subgoal_reach"},     // fraction of intervals ending within eval.reach_distance of g
        {"subgoal_progress"},  // mean of 1 - ||phi(s_end) - g|| / ||phi(s_start) - g||
        {"delta_norm"},        // mean ||delta||: how far the high level asks to go
        {"phi_norm"},          // mean ||phi(s_t)||: the size of phi's outputs
        {"phi_step"},          // mean ||phi(s_t+1) - phi(s_t)||: motion per env step in phi
        // An exploration bonus (EMI): the mean bonus added to the rewards of the updates' batches.
        {"intrinsic_reward"}};
  }();
  return columns;
}

const std::shared_ptr<const io::LogColumns>& Agent::log_columns() const {
  if (!log_columns_)
    log_columns_ = std::make_shared<const io::LogColumns>(io::concat_columns(shared_log_columns(), own_log_columns()));
  return log_columns_;
}

EpisodeStats Agent::episode_stats() const {
  EpisodeStats stats(log_columns());
  stats.episode = episode_;
  return stats;
}

EpisodeStats Agent::train_episode(bool collect_only) {
  EpisodeStats stats = episode_stats();
  const auto started = LoopClock::now();
  const envs::Obs& first = train_env_->reset();
  timers_.env += seconds_since(started);
  collect(first, stats, collect_only);
  timers_.stepping += seconds_since(started);
  end_episode(stats, collect_only);
  finish_episode(stats);
  return stats;
}

void Agent::finish_episode(EpisodeStats& stats) {
  stats.set("final_distance", goal_distance(train_env_->obs()));
  if (auto* chain = dynamic_cast<envs::NChain*>(train_env_.get())) stats.set("coverage", chain->coverage());
  ++episode_;
  stats.env_steps = env_steps_;
}

bool Agent::evaluation_due() const {
  const long e = episode_ - 1;  // the episode just trained
  return e > 0 && e % config_.eval.interval == 0;
}

Agent::Evaluation Agent::evaluate_success(envs::GoalEnv& env, int episodes) {
  int successes = 0;
  double distance = 0;
  for (int i = 0; i < episodes; ++i) {
    successes += rollout(env, {});
    distance += goal_distance(env.obs());
  }
  return {static_cast<double>(successes) / episodes, distance / episodes};
}

EvalStats Agent::evaluate() {
  EvalStats e;
  e.episode = episode_ - 1;  // the episode after which it ran
  e.env_steps = env_steps_;
  const Evaluation hard = evaluate_success(*test_env_, config_.eval.episodes);
  const Evaluation random = evaluate_success(random_goal_env(), config_.eval.episodes);
  e.hard_success = hard.success;
  e.hard_final_distance = hard.final_distance;
  e.random_success = random.success;
  e.random_final_distance = random.final_distance;
  after_evaluation(e);
  return e;
}

void Agent::env_state(rl::StateIo& io) {
  io.rng("rng.train_env", train_env_->rng());
  io.rng("rng.test_env", test_env_->rng());
  if (random_env_) io.rng("rng.random_env", random_env_->rng());
  std::vector<uint8_t> extra = train_env_->extra_state();
  io.bytes("train_env.extra", extra);
  if (io.loading()) train_env_->set_extra_state(extra);
}

void Agent::save(io::Archive& ar, bool for_export) {
  rl::StateIo io = for_export ? rl::StateIo::exporting(ar) : rl::StateIo::saving(ar);
  state(io);
}

void Agent::load(const io::Archive& ar) {
  rl::StateIo io = rl::StateIo::loading(ar);
  state(io);
}

void Agent::load_transfer(const io::Archive&, bool) {
  throw ConfigError(fmt::format("method '{}' has no learned part to transfer (--init-from)", method()));
}

void Agent::load_part(const io::Archive&, const std::string& part) {
  const std::vector<std::string> names = parts();
  throw ConfigError(names.empty()
                        ? fmt::format("method '{}' has no parts to take from another checkpoint", method())
                        : fmt::format("method '{}' has no part '{}' (its parts: {})", method(), part,
                                      fmt::join(names, ", ")));
}

const std::vector<float>& Agent::Policy::delta() const {
  static const std::vector<float> none;
  return none;
}

const std::vector<float>& Agent::Policy::subgoal() const { return delta(); }

bool Agent::rollout(envs::GoalEnv& env, const std::function<void(const RolloutStep&)>& on_step) {
  const std::unique_ptr<Policy> policy = greedy_policy();
  std::vector<float> action(env.spec().action.dim()), latent;
  const int limit = env.spec().max_episode_steps;
  const envs::Obs& obs = env.reset();
  policy->reset();
  for (int t = 0; t < limit; ++t) {
    const bool decision = policy->act(obs, action);
    if (on_step) {
      policy->latent(obs, latent);
      on_step({t, decision, obs.observation, obs.achieved_goal, latent, policy->delta(),
               policy->subgoal()});
    }
    const envs::Step s = env.step(action);
    // The rollout ends at the env's done (success for mazes) or the time limit; its success
    // is the success flag of that last step.
    if ((s.success && env.spec().success_ends_episode) || s.truncated) {
      if (on_step) {
        policy->latent(obs, latent);
        on_step({t + 1, false, obs.observation, obs.achieved_goal, latent, policy->delta(),
                 policy->subgoal()});
      }
      return s.success;
    }
  }
  return false;
}

}  // namespace lesson::hrl
