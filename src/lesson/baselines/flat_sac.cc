#include "lesson/baselines/flat_sac.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include "lesson/concurrency/machine.h"
#include "lesson/envs/nchain.h"

namespace lesson::baselines {
using hrl::EpisodeStats;
using hrl::LoopClock;
using hrl::seconds_since;
using hrl::stream_seed;


FlatLearner::FlatLearner(int obs_dim, int goal_dim, int act_dim, double action_max, const hrl::TrainConfig& config,
                         Rng& init_rng)
    : config_(config.section<FlatConfig>()),
      obs_dim_(obs_dim),
      scale_(config.section<FlatConfig>().unit_actions ? 1.0 : action_max),
      to_env_(action_max / scale_),
      sac_(obs_dim + goal_dim, act_dim, scale_, config.section<FlatConfig>().sac, init_rng),
      replay_(config.section<FlatConfig>().buffer_size, obs_dim + goal_dim, act_dim) {
  sac_.use_onednn(config.run.onednn);
  sac_.use_raw(config.run.raw_passes);
}

void FlatLearner::input(const envs::Obs& obs, std::vector<float>& x) const {
  std::copy(obs.observation.begin(), obs.observation.end(), x.begin());
  std::copy(obs.desired_goal.begin(), obs.desired_goal.end(), x.begin() + obs_dim_);
}

void FlatLearner::to_env(std::span<float> action) const {
  if (to_env_ != 1) rl::scale_actions(action, action, to_env_);
}

void FlatLearner::explore(std::span<const float> x, long env_steps, std::span<float> action, Rng& explore_rng,
                          Rng& sac_rng) const {
  if (env_steps < config_.random_steps) {
    for (auto& a : action) a = static_cast<float>(explore_rng.uniform(-scale_, scale_));
  } else {
    sac_.act(x, action, /*deterministic=*/false, sac_rng);
  }
}

void FlatLearner::update(EpisodeStats& stats, hrl::LoopTimers& timers, Rng& replay_rng, Rng& sac_rng,
                         concurrency::Worker* worker, Bonus* bonus, Rng* bonus_rng) {
  if (replay_.size() <= config_.batch) return;
  const auto t0 = LoopClock::now();
  for (int u = 0; u < config_.updates_per_step; ++u) {
    rl::SacLosses l;
    if (bonus) {
      replay_.sample(config_.batch, replay_rng, sampled_);
      stats.average("intrinsic_reward", bonus->reshape(sampled_, config_.batch, replay_, *bonus_rng),
                    stats.get("low_updates"));
      l = sac_.update_sampled(sampled_, config_.batch, sac_rng, worker);
    } else {
      l = sac_.update_from(replay_, config_.batch, replay_rng, sac_rng, sampled_, worker);
    }
    const double seen = stats.get("low_updates");
    stats.average("low_actor_loss", l.policy, seen);
    stats.average("low_critic_loss", l.critic, seen);
    stats.average("low_q", l.q_mean, seen);
    stats.add("low_updates", 1);
    ++timers.low_updates;
  }
  timers.low_update += seconds_since(t0);
}

FlatLearner::Stepped FlatLearner::step(envs::GoalEnv& env, std::span<const float> x, std::span<const float> action,
                                       std::vector<float>& next_x, EpisodeStats& stats, hrl::LoopTimers& timers) {
  replay_action_.assign(action.begin(), action.end());
  env_action_.assign(action.begin(), action.end());
  to_env(env_action_);
  const auto t0 = LoopClock::now();
  Stepped out{env.step(env_action_)};
  timers.env += seconds_since(t0);
  env.to_replay_action(replay_action_);  // Quirk E2 (Point)
  ++timers.steps;
  input(*out.step.obs, next_x);
  out.done = out.step.success && env.spec().success_ends_episode;
  replay_.push(x, replay_action_, static_cast<float>(out.step.reward), next_x, out.done ? 0.f : 1.f);
  stats.add("high_reward", out.step.reward);
  if (out.step.success) stats.set("train_success", 1);
  return out;
}

void FlatLearner::state(rl::StateIo& io) {
  rl::StateIo own = io.scope("flat");
  sac_.state(own);
  rl::StateIo buffer = io.scope("flat_replay");
  replay_.state(buffer);
}

MemoryEstimate FlatSac::memory_estimate(const hrl::TrainConfig& c, const envs::EnvSpec& env) {
  const double s = double(env.observation.dim()), g = double(env.desired_goal.dim()), a = double(env.action.dim());
  const double steps = double(c.run.total_steps);
  MemoryEstimate e;
  e.nets("flat.hidden: policy", s + g, c.section<FlatConfig>().sac.hidden, 2 * a, 1);
  e.nets("flat.hidden: two Q networks", s + g + a, c.section<FlatConfig>().sac.hidden, 1, 2, 2);
  e.replay("flat.buffer_size: replay", MemoryEstimate::held(c.section<FlatConfig>().buffer_size, steps, 1), 2 * (s + g) + a + 2);
  return e;
}

FlatSac::FlatSac(hrl::TrainConfig config, BonusMaker bonus)
    : Agent(std::move(config)),
      obs_dim_(static_cast<int>(train_env_->spec().observation.dim())),
      goal_dim_(static_cast<int>(train_env_->spec().desired_goal.dim())),
      act_dim_(static_cast<int>(train_env_->spec().action.dim())),
      action_max_(train_env_->spec().action_max),
      sac_rng_(stream_seed(config_.run.seed, 4)),
      bonus_rng_(stream_seed(config_.run.seed, 6)),
      flat_(obs_dim_, goal_dim_, act_dim_, action_max_, config_, init_rng_),
      bonus_(bonus ? bonus(config_, obs_dim_, act_dim_, flat_.scale(), init_rng_) : nullptr),
      x_(obs_dim_ + goal_dim_),
      next_x_(obs_dim_ + goal_dim_),
      action_(act_dim_) {
  if (config_.env.goal_mode != "train")
    throw ConfigError("env.goal_mode: training needs 'train' (evaluation makes its own env)");
}

FlatSac::~FlatSac() = default;

void FlatSac::collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) {
  flat_.input(first, x_);
  for (;;) {
    const auto t0 = LoopClock::now();
    flat_.explore(x_, env_steps_, action_, explore_rng_, sac_rng_);
    timers_.act += seconds_since(t0);
    if (!collect_only) flat_.update(stats, timers_, replay_rng_, sac_rng_, worker_.get(), bonus_.get(), &bonus_rng_);
    if (bonus_ && !collect_only && flat_.replay().size() >= bonus_->batch()) {
      const auto t0 = LoopClock::now();
      stats.average("phi_loss", bonus_->learn(flat_.replay(), bonus_rng_).loss, stats.get("phi_updates"));
      stats.add("phi_updates", 1);
      ++timers_.phi_updates;
      timers_.phi_update += seconds_since(t0);
    }
    const auto [s, done] = flat_.step(*train_env_, x_, action_, next_x_, stats, timers_);
    ++env_steps_;
    std::swap(x_, next_x_);
    if (done || s.truncated) break;
  }
}

namespace {

class FlatPolicy final : public hrl::Agent::Policy {
 public:
  FlatPolicy(FlatSac& agent, int x_dim) : agent_(agent), x_(x_dim) {}
  void reset() override {}
  bool act(const envs::Obs& obs, std::span<float> action) override {
    agent_.greedy_action(obs, x_, action);
    return false;
  }

 private:
  FlatSac& agent_;
  std::vector<float> x_;
};

}  // namespace

std::unique_ptr<hrl::Agent::Policy> FlatSac::greedy_policy() {
  return std::make_unique<FlatPolicy>(*this, obs_dim_ + goal_dim_);
}

void FlatSac::greedy_action(const envs::Obs& obs, std::vector<float>& x, std::span<float> action) {
  flat_.input(obs, x);
  flat_.sac().act(x, action, /*deterministic=*/true, sac_rng_);
  flat_.to_env(action);
}

int FlatSac::warmup_episodes() const { return flat_.warmup_episodes(train_env_->spec().max_episode_steps); }

double FlatSac::update_flops() const {
  return 2.0 * static_cast<double>(config_.section<FlatConfig>().batch) * static_cast<double>(flat_.sac().macs_per_update_row()) *
         static_cast<double>(timers_.low_updates);
}

void FlatSac::state(rl::StateIo& io) {
  io.dims("flat.dims", "obs/goal/action", {obs_dim_, goal_dim_, act_dim_});
  run_state(io, "flat.counters");
  io.rng("rng.sac", sac_rng_);
  if (bonus_) io.rng("rng.bonus", bonus_rng_);
  flat_.state(io);
  if (bonus_) {
    rl::StateIo own_bonus = io.scope("bonus");
    bonus_->state(own_bonus);
  }
}

}  // namespace lesson::baselines
