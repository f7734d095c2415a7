#include "lesson/hrl/trainer.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <thread>

#include "lesson/concurrency/machine.h"
#include "lesson/envs/nchain.h"
#include "lesson/hrl/methods.h"
#include "lesson/hrl/schedule.h"
#include "lesson/io/archive.h"
#include "lesson/util/distance.h"

namespace lesson::hrl {
namespace {


const Method& hierarchical_method(const TrainConfig& c) {
  for (const Method& m : methods())
    if (m.name == c.phi.method) return m;
  throw ConfigError(fmt::format(
      "phi.method = '{}' has no subgoal space for the hierarchical trainer; its methods: {}",
      c.phi.method, fmt::join(method_names(), ", ")));
}

std::unique_ptr<subgoal::Space> make_space(const TrainConfig& c, int obs_dim, Rng& init_rng) {
  return hierarchical_method(c).make_space(c, obs_dim, init_rng);
}

std::unique_ptr<subgoal::Exploration> make_exploration(const TrainConfig& c) {
  const Method& m = hierarchical_method(c);
  return m.make_exploration ? m.make_exploration(c) : nullptr;
}

int replay_capacity(const LowSection& low, int T) {
  return low.buffer_episodes > 0 ? low.buffer_episodes : std::max(1, 1'000'000 / T);
}

}  // namespace

Trainer::Trainer(TrainConfig config)
    : Agent(std::move(config)),
      obs_dim_(static_cast<int>(train_env_->spec().observation.dim())),
      goal_dim_(static_cast<int>(train_env_->spec().desired_goal.dim())),
      act_dim_(static_cast<int>(train_env_->spec().action.dim())),
      episode_steps_(train_env_->spec().max_episode_steps),
      action_max_(train_env_->spec().action_max),
      sac_rng_(stream_seed(config_.run.seed, 4)),
      // The parts draw their initial weights from init_rng_ in this order.
      space_(make_space(config_, obs_dim_, init_rng_)),
      subgoal_dim_(space_->dim()),
      low_(make_low_level(obs_dim_, subgoal_dim_, act_dim_, action_max_, config_.low, init_rng_)),
      high_(std::make_unique<HighLevel>(obs_dim_ + goal_dim_, subgoal_dim_, episode_steps_, config_.high, init_rng_)),
      explore_(make_exploration(config_)),
      low_replay_(replay_capacity(config_.low, episode_steps_),
                  {episode_steps_, obs_dim_, subgoal_dim_, act_dim_,
                   static_cast<int>(train_env_->spec().achieved_goal.dim())}) {
  config_.validate(episode_steps_);
  low_->use_onednn(config_.run.onednn);
  low_->use_raw(config_.run.raw_passes, worker_.get());
  if (config_.low.fresh_phi) low_->use_fresh_phi(space_.get(), config_.high.c, config_.high.subgoal_clip);
  high_->use_raw(config_.run.raw_passes);
  high_->use_onednn(config_.run.onednn);

  episode_data_.resize(low_replay_.layout());
  x_.resize(obs_dim_ + goal_dim_);
  last_x_ = x_;
  delta_.resize(subgoal_dim_);
  last_delta_ = delta_;
  subgoal_.resize(subgoal_dim_);
  ag_.resize(subgoal_dim_);
  ag_next_.resize(subgoal_dim_);
  action_.resize(act_dim_);
  replay_action_.resize(act_dim_);
  step_reward_.resize(episode_steps_);
  step_success_.resize(episode_steps_);
}

bool Trainer::phi_frozen() const {
  return low_frozen_ || (config_.phi.freeze_at_step > 0 && env_steps_ >= config_.phi.freeze_at_step) ||
         (explore_ && explore_->freezes_phi());
}

void Trainer::high_input(const envs::Obs& obs, std::vector<float>& x) const {
  std::copy(obs.observation.begin(), obs.observation.end(), x.begin());  // s ⊕ G
  std::copy(obs.desired_goal.begin(), obs.desired_goal.end(), x.begin() + obs_dim_);
}

void Trainer::update_high(EpisodeStats& stats, concurrency::Worker* worker) {
  const auto t0 = LoopClock::now();
  const std::optional<rl::SacLosses> l = high_->update(replay_rng_, sac_rng_, worker);
  if (!l) return;  // not more than a batch stored yet
  const double seen = stats.get("high_updates");
  stats.average("high_critic_loss", l->critic, seen);
  stats.average("high_policy_loss", l->policy, seen);
  stats.average("high_q", l->q_mean, seen);
  stats.add("high_updates", 1);
  timers_.high_update += seconds_since(t0);
  ++timers_.high_updates;
}

void Trainer::update_low(EpisodeStats& stats, int index) {
  const auto t0 = LoopClock::now();
  const rl::LowLosses l = low_->update(low_replay_, index, replay_rng_, sac_rng_);
  const double seen = stats.get("low_updates");
  stats.average("low_actor_loss", l.actor, seen);
  stats.average("low_critic_loss", l.critic, seen);
  stats.average("low_q", l.q_mean, seen);
  stats.add("low_updates", 1);
  timers_.low_update += seconds_since(t0);
  ++timers_.low_updates;
}

void Trainer::learn_phi(EpisodeStats& stats) {
  const auto t0 = LoopClock::now();
  record_phi(stats, space_->learn());
  timers_.phi_update += seconds_since(t0);
}

void Trainer::record_phi(EpisodeStats& stats, const subgoal::UpdateStats& u) {
  const double seen = stats.get("phi_updates");
  stats.average("phi_loss", u.loss, seen);
  stats.average("phi_slowness", u.slowness, seen);
  stats.average("phi_push", u.push, seen);
  stats.average("phi_hinge_active", u.hinge_active, seen);
  space_->record_update(stats, u, seen);
  stats.add("phi_updates", 1);
  timers_.phi_updates += u.steps;
}

void Trainer::learn_phi_round(EpisodeStats& stats, long episode) {
  const auto t0 = LoopClock::now();
  if (const std::optional<subgoal::UpdateStats> u = space_->learn_after_episode(low_replay_, episode, replay_rng_))
    record_phi(stats, *u);
  timers_.phi_update += seconds_since(t0);
}

// ---- one training episode --------------------------------------------------------------------

// The episode's flags and statistics, and each env step as the four parts of schedule.h. The
// learn part samples only episodes stored before this one; phi's update of step t is drawn at
// step t and taken beside step t+1's env step, so consume(t) encodes with phi as it was.
class Trainer::EpisodeRun final : public StepParts {
 public:
  EpisodeRun(Trainer& trainer, EpisodeStats& stats, bool collect_only)
      : trainer_(trainer),
        stats_(stats),
        collect_only_(collect_only),
        phi_learns_(trainer.space_->learns_per_step()),
        learns_in_rounds_(trainer.space_->learnable() && !phi_learns_),
        low_learns_per_step_(trainer.config_.low.update_every_step && !collect_only &&
                             !trainer.low_frozen_) {}

  bool low_learns_per_step() const { return low_learns_per_step_; }

  // s_0 (the env was just reset) and phi(s_0) (algorithm.md 2.4 steps 2-4).
  void start(const envs::Obs& first) {
    if (trainer_.goal_dim_ >= 2 && first.desired_goal[1] >= 8) ++trainer_.furthest_task_episodes_;  // Quirk A6
    const auto t0 = LoopClock::now();
    trainer_.space_->encode_one(first.observation, trainer_.ag_);
    trainer_.timers_.phi_encode += seconds_since(t0);
    std::copy(first.observation.begin(), first.observation.end(), trainer_.episode_data_.obs.begin());
    std::copy(first.achieved_goal.begin(), first.achieved_goal.end(), trainer_.episode_data_.pos.begin());
  }

  // A high-level decision at step t0 (step 6): the previous interval's transition is
  // stored now that its next state is known; the new subgoal is phi(s_t0) + delta, with phi
  // as encoded at the previous step (Quirk A1b).
  void decide() {
    Trainer& trainer = trainer_;
    trainer.high_input(obs(), trainer.x_);
    if (have_last_) trainer.high_->store(trainer.last_x_, trainer.last_delta_, last_reward_, trainer.x_, done_);
    const auto t0 = LoopClock::now();
    // The method's own subgoal (HESS's count-based one) is absolute and unclipped; the high
    // level stores it as the delta from phi(s_t0), as the policy's.
    if (trainer.explore_ && !collect_only_ &&
        trainer.explore_->choose(trainer.episode_, t0_, trainer.ag_, trainer.low_replay_, *trainer.space_, trainer.explore_rng_, trainer.subgoal_)) {
      for (int i = 0; i < trainer.subgoal_dim_; ++i) trainer.delta_[i] = trainer.subgoal_[i] - trainer.ag_[i];
    } else {
      trainer.high_->choose(trainer.x_, trainer.episode_, trainer.explore_rng_, trainer.sac_rng_, trainer.delta_);
      absolute_subgoal(trainer.ag_, trainer.delta_, trainer.config_.high.subgoal_clip, trainer.subgoal_);
    }
    trainer.timers_.act += seconds_since(t0);
    t0_ += trainer.config_.high.c;
    interval_start_distance_ = l2_distance(trainer.ag_, trainer.subgoal_);
    delta_sum_ += l2_norm(trainer.delta_);
    ++intervals_;
    trainer.last_x_ = trainer.x_;
    trainer.last_delta_ = trainer.delta_;
    last_reward_ = 0.f;
    done_ = false;
    have_last_ = true;
    high_due_ = !collect_only_;
  }

  void act(int t) override {
    Trainer& trainer = trainer_;
    const auto t0 = LoopClock::now();
    trainer.low_->act(obs_row(t), trainer.subgoal_, /*explore=*/!trainer.low_frozen_, trainer.explore_rng_, trainer.action_);
    trainer.timers_.act += seconds_since(t0);
    trainer.replay_action_ = trainer.action_;
    trainer.train_env_->to_replay_action(trainer.replay_action_);  // Quirk E2 (Point)
    std::copy(trainer.replay_action_.begin(), trainer.replay_action_.end(),
              trainer.episode_data_.action.begin() + t * trainer.act_dim_);
  }

  void env(int t) override {
    Trainer& trainer = trainer_;
    const auto t0 = LoopClock::now();
    const envs::Step step = trainer.train_env_->step(trainer.action_);
    trainer.timers_.env += seconds_since(t0);
    trainer.step_reward_[t] = step.reward;
    trainer.step_success_[t] = step.success;
    std::copy(obs().observation.begin(), obs().observation.end(),
              trainer.episode_data_.obs.begin() + (t + 1) * trainer.obs_dim_);
    const int pos_dim = trainer.low_replay_.layout().pos_dim;
    std::copy(obs().achieved_goal.begin(), obs().achieved_goal.end(),
              trainer.episode_data_.pos.begin() + (t + 1) * pos_dim);
  }

  // Steps 14 and 6.5: the previous step's phi update, this interval's high-level update (once, at
  // its first step), this step's phi batch, the paper's per-step low-level update.
  void learn(int t, concurrency::Worker* worker) override {
    Trainer& trainer = trainer_;
    ++trainer.env_steps_;
    ++trainer.timers_.steps;
    const bool phi_due = phi_learns_ && !collect_only_ && trainer.episode_ > trainer.config_.phi.start_episode &&
                         !trainer.phi_frozen() && trainer.low_replay_.size() > 0;
    if (phi_pending_) trainer.learn_phi(stats_);  // before its triplet buffer is drawn again
    if (high_due_) trainer.update_high(stats_, worker);
    high_due_ = false;
    if (phi_due) trainer.space_->sample(trainer.low_replay_, trainer.replay_rng_);
    if (low_learns_per_step_ && trainer.low_replay_.size() > 0) trainer.update_low(stats_, t);
    phi_pending_ = phi_due;
  }

  void consume(int t) override {
    Trainer& trainer = trainer_;
    if (trainer.step_success_[t]) {
      done_ = true;
      stats_.set("train_success", 1);
    }
    const auto t0 = LoopClock::now();
    trainer.space_->encode_one(obs_row(t + 1), trainer.ag_next_);
    trainer.timers_.phi_encode += seconds_since(t0);
    if (!done_) last_reward_ += static_cast<float>(trainer.step_reward_[t]);  // to the first success
    stats_.add("high_reward", trainer.step_reward_[t]);
    // Diagnostics (no effect on training): how far each interval asks to go and gets.
    const double to_subgoal = l2_distance(trainer.ag_next_, trainer.subgoal_);
    subgoal_distance_sum_ += to_subgoal;
    phi_norm_sum_ += l2_norm(trainer.ag_);
    phi_step_sum_ += l2_distance(trainer.ag_next_, trainer.ag_);
    if ((t + 1) % trainer.config_.high.c == 0 || t + 1 == trainer.episode_steps_) {  // the interval's last step
      reach_sum_ += to_subgoal <= trainer.config_.eval.reach_distance ? 1 : 0;
      progress_sum_ += interval_start_distance_ > 0 ? 1 - to_subgoal / interval_start_distance_ : 0;
    }
    if (trainer.explore_) trainer.explore_->visit(trainer.episode_, trainer.ag_);  // s_t
    const int k = trainer.subgoal_dim_;
    std::copy(trainer.ag_.begin(), trainer.ag_.end(), trainer.episode_data_.ag.begin() + t * k);
    std::copy(trainer.subgoal_.begin(), trainer.subgoal_.end(), trainer.episode_data_.goal.begin() + t * k);
    std::swap(trainer.ag_, trainer.ag_next_);
  }

  // Step 15: the last phi update, the last of the episode's steps.
  void finish_steps() {
    if (phi_pending_) trainer_.learn_phi(stats_);
  }

  // Steps 16-18: the last high-level transition (not terminal), the episode into the buffer,
  // the statistics, the reference's burst of low-level updates.
  void finish() {
    Trainer& trainer = trainer_;
    const int T = trainer.episode_steps_;
    std::copy(trainer.ag_.begin(), trainer.ag_.end(), trainer.episode_data_.ag.begin() + T * trainer.subgoal_dim_);
    trainer.high_input(obs(), trainer.x_);
    trainer.high_->store(trainer.last_x_, trainer.last_delta_, last_reward_, trainer.x_, done_);
    trainer.low_replay_.store(trainer.episode_data_);
    stats_.set("subgoal_distance", subgoal_distance_sum_ / T);
    stats_.set("subgoal_reach", reach_sum_ / intervals_);
    stats_.set("subgoal_progress", progress_sum_ / intervals_);
    stats_.set("delta_norm", delta_sum_ / intervals_);
    stats_.set("phi_norm", phi_norm_sum_ / T);
    stats_.set("phi_step", phi_step_sum_ / T);
    if (!trainer.low_frozen_ && !collect_only_ && !trainer.config_.low.update_every_step)
      for (int n = 0; n < trainer.config_.low.updates_per_episode; ++n) trainer.update_low(stats_, n);
    // A space that learns in rounds (HESS), between the method's bookkeeping of the episode
    // and its tables' rebuild with the new phi, in the reference's order.
    if (trainer.explore_ && !collect_only_) {
      trainer.explore_->visit(trainer.episode_, trainer.ag_);  // s_T
      trainer.explore_->episode_done(trainer.episode_, stats_.get("train_success") > 0);
      trainer.explore_->record_episode(stats_);
    }
    if (learns_in_rounds_ && !collect_only_ && !trainer.phi_frozen()) trainer.learn_phi_round(stats_, trainer.episode_);
    if (trainer.explore_ && !collect_only_) trainer.explore_->after_phi_round(trainer.episode_, trainer.low_replay_, *trainer.space_);
  }

 private:
  const envs::Obs& obs() const { return trainer_.train_env_->obs(); }  // refreshed in place each step
  std::span<const float> obs_row(int t) const {  // s_t as stored in the episode
    return {trainer_.episode_data_.obs.data() + static_cast<size_t>(t) * trainer_.obs_dim_,
            static_cast<size_t>(trainer_.obs_dim_)};
  }

  Trainer& trainer_;
  EpisodeStats& stats_;
  const bool collect_only_, phi_learns_, learns_in_rounds_, low_learns_per_step_;
  bool have_last_ = false, done_ = false, high_due_ = false, phi_pending_ = false;
  int t0_ = 0;  // the next decision's step
  float last_reward_ = 0.f;  // the current interval's env rewards, up to its first success
  double interval_start_distance_ = 0, subgoal_distance_sum_ = 0, reach_sum_ = 0,
         progress_sum_ = 0, delta_sum_ = 0, phi_norm_sum_ = 0, phi_step_sum_ = 0;
  int intervals_ = 0;
};

Trainer::~Trainer() = default;  // here, where EpisodeRun is complete

void Trainer::collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) {
  auto episode = std::make_unique<EpisodeRun>(*this, stats, collect_only);
  EpisodeRun& run = *episode;
  low_->start_episode(episode_);  // step 1: the low level's learning-rate schedule
  run.start(first);
  const int c = config_.high.c;
  for (int t0 = 0; t0 < episode_steps_; t0 += c) {
    run.decide();
    const int t1 = std::min(t0 + c, episode_steps_);
    if (worker_ && !run.low_learns_per_step())
      run_pipelined(run, t0, t1, *worker_, progress_);
    else  // serial, or learning beside each env step (the next action may need its update)
      run_in_step(run, t0, t1, worker_.get());
  }
  run.finish_steps();
  episode_run_ = std::move(episode);  // only a fully collected episode goes on to end_episode
}

void Trainer::end_episode(EpisodeStats&, bool) {
  // The episode's own stats and flags, as collect made it (the same objects as the arguments).
  const std::unique_ptr<EpisodeRun> episode = std::move(episode_run_);
  episode->finish();
}

// ---- evaluation ----------------------------------------------------------------------------

namespace {

class TrainerPolicy final : public Agent::Policy {
 public:
  TrainerPolicy(Trainer& trainer, int obs_dim, int goal_dim, int k)
      : trainer_(trainer), x_(obs_dim + goal_dim), base_(k), delta_(k), goal_(k) {}
  void reset() override { t_ = 0; }
  bool act(const envs::Obs& obs, std::span<float> action) override {
    const bool decision = t_++ % trainer_.config().high.c == 0;
    if (decision) trainer_.greedy_subgoal(obs, x_, base_, delta_, goal_);
    trainer_.greedy_action(obs, goal_, action);
    return decision;
  }
  void latent(const envs::Obs& obs, std::vector<float>& out) const override {
    out.resize(base_.size());
    trainer_.space().encode_one(obs.observation, out);
  }
  const std::vector<float>& delta() const override { return delta_; }
  const std::vector<float>& subgoal() const override { return goal_; }

 private:
  Trainer& trainer_;
  long t_ = 0;
  std::vector<float> x_, base_, delta_, goal_;
};

}  // namespace

std::unique_ptr<Agent::Policy> Trainer::greedy_policy() {
  return std::make_unique<TrainerPolicy>(*this, obs_dim_, goal_dim_, subgoal_dim_);
}

void Trainer::greedy_subgoal(const envs::Obs& obs, std::vector<float>& x, std::vector<float>& base,
                             std::vector<float>& delta, std::vector<float>& goal) {
  high_input(obs, x);
  high_->act_greedy(x, sac_rng_, delta);
  space_->encode_one(obs.observation, base);
  absolute_subgoal(base, delta, config_.high.subgoal_clip, goal);
}

void Trainer::greedy_action(const envs::Obs& obs, std::span<const float> goal, std::span<float> action) {
  low_->act(obs.observation, goal, /*explore=*/false, explore_rng_, action);
}

void Trainer::after_evaluation(const EvalStats& e) {
  hard_success_log_.push_back(e.hard_success);
  if (config_.eval.early_stop && !low_frozen_) {
    const size_t n = std::min<size_t>(config_.eval.early_stop_window, hard_success_log_.size());
    const double recent =
        std::accumulate(hard_success_log_.end() - n, hard_success_log_.end(), 0.0) / n;
    const long e_idx = episode_ - 1;
    if (recent >= config_.eval.early_stop_success ||
        (config_.eval.early_stop_episode > 0 && e_idx > config_.eval.early_stop_episode))
      low_frozen_ = true;  // phi and the low level stop learning; the low level acts greedily
  }
}

MemoryEstimate Trainer::memory_estimate(const TrainConfig& c, const envs::EnvSpec& env) {
  const double s = double(env.observation.dim()), g = double(env.desired_goal.dim()), a = double(env.action.dim());
  const double T = std::max(env.max_episode_steps, 1), steps = double(c.run.total_steps);
  const double k = c.phi.slowness.dim;  // the subgoal space's size (2 for every space here)
  MemoryEstimate e;
  e.nets("high.hidden: policy", s + g, c.high.sac.hidden, 2 * k, 1);
  e.nets("high.hidden: two Q networks", s + g + k, c.high.sac.hidden, 1, 2, 2);
  e.replay("high.buffer_size: replay", MemoryEstimate::held(c.high.buffer_size, steps, 1.0 / c.high.c),
           2 * (s + g) + k + 2);
  e.nets("phi.hidden", s, c.phi.slowness.hidden, k, 1);
  if (c.low.algo == "sac") {
    e.nets("low.sac_hidden: policy", s + k, c.low.sac.hidden, 2 * a, 1);
    e.nets("low.sac_hidden: two Q networks", s + k + a, c.low.sac.hidden, 1, 2, 2);
  } else {
    e.nets("low.actor_hidden", s + k, c.low.ddpg.actor_hidden, a, 1, 1);
    e.nets("low.critic_hidden", s + k + a, c.low.ddpg.critic_hidden, 1, 1, 1);
  }
  // Per step: s, the achieved goal, the action, the subgoal and its phi values.
  const double episodes = c.low.buffer_episodes > 0 ? c.low.buffer_episodes : std::floor(1e6 / T);
  e.replay("low.buffer_episodes: replay", MemoryEstimate::held(episodes, steps, 1 / T) * (T + 1),
           s + g + a + 3 * k + 2);
  return e;
}

int64_t Trainer::macs_low_update() const { return low_->macs_per_update(); }
int64_t Trainer::macs_high_update() const { return high_->macs_per_update(); }
int64_t Trainer::macs_phi_update() const { return space_->macs_per_update(); }

int Trainer::warmup_episodes() const {
  // Enough episodes for the high-level buffer to exceed its batch.
  const int per_episode = (episode_steps_ + config_.high.c - 1) / config_.high.c;
  return config_.high.batch / per_episode + 2;
}

double Trainer::update_flops() const {
  return 2.0 * (static_cast<double>(macs_low_update()) * timers_.low_updates +
                static_cast<double>(macs_phi_update()) * timers_.phi_updates +
                static_cast<double>(macs_high_update()) * timers_.high_updates);
}

// ---- checkpoints ---------------------------------------------------------------------------

io::LogColumns Trainer::own_log_columns() const {
  return io::concat_columns(space_->log_columns(), explore_ ? explore_->log_columns() : io::LogColumns{});
}

void Trainer::state(rl::StateIo& io) {
  io.dims("trainer.dims", "obs/goal/action/k/T", {obs_dim_, goal_dim_, act_dim_, subgoal_dim_, episode_steps_});
  run_state(io, "trainer.counters", furthest_task_episodes_, low_frozen_);
  io.doubles("trainer.hard_success_log", hard_success_log_);
  io.rng("rng.sac", sac_rng_);
  rl::StateIo phi = io.scope("phi");
  space_->state(phi);
  rl::StateIo low = io.scope("low");
  low_->state(low);
  high_->state(io);  // high.* and high_replay.*
  rl::StateIo replay = io.scope("low_replay");
  low_replay_.state(replay);
  if (explore_) explore_->state(io);  // hess.* entries (none for the methods without one)
}

void Trainer::load_transfer(const io::Archive& ar, bool with_low_critic) {
  rl::StateIo phi = rl::StateIo::loading(ar).scope("phi");
  space_->load_transfer(phi);
  rl::StateIo low = rl::StateIo::loading(ar).scope("low");
  low_->load_transfer(low, with_low_critic);
}

void Trainer::load_part(const io::Archive& ar, const std::string& part) {
  rl::StateIo io = rl::StateIo::loading(ar);
  if (part == "phi") {
    rl::StateIo phi = io.scope("phi");
    space_->state(phi);
  } else if (part == "low") {
    rl::StateIo low = io.scope("low");
    low_->state(low);
  } else if (part == "high") {
    high_->learner_state(io);
  } else {
    Agent::load_part(ar, part);
  }
}

}  // namespace lesson::hrl
