#include "lesson/baselines/dco.h"

#include <c10/core/InferenceMode.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "lesson/envs/nchain.h"

namespace lesson::baselines {
using hrl::EpisodeStats;
using hrl::LoopClock;
using hrl::seconds_since;
using hrl::stream_seed;

torch::Tensor smdp_target(const torch::Tensor& reward, const torch::Tensor& steps, const torch::Tensor& mask,
                          const torch::Tensor& q_next, const torch::Tensor& applicable, double gamma) {
  const torch::Tensor best =
      std::get<0>(q_next.masked_fill(applicable.logical_not(), -std::numeric_limits<float>::infinity()).max(1));
  return reward + mask * torch::pow(gamma, steps) * best;
}

double option_epsilon(long t, double start, double end, long steps) {
  const double progress = std::min(1.0, static_cast<double>(t) / static_cast<double>(steps));
  return start + (end - start) * progress;
}

// ---- option-level transitions ------------------------------------------------------------

OptionReplay::OptionReplay(int capacity, int obs_dim, int goal_dim)
    : obs_dim_(obs_dim), goal_dim_(goal_dim), rows_(capacity, 2 * obs_dim + goal_dim + 4) {}

void OptionReplay::push(const Transition& t) {
  float* row = rows_.push();
  row = std::copy(t.start.begin(), t.start.end(), row);
  row = std::copy(t.goal.begin(), t.goal.end(), row);
  *row++ = static_cast<float>(t.option);
  *row++ = t.reward;
  row = std::copy(t.end.begin(), t.end.end(), row);
  *row++ = static_cast<float>(t.steps);
  *row = t.mask;
}

void OptionReplay::sample(int n, Rng& rng, Batch& b) const {
  std::vector<int> picked;
  rows_.sample(n, rng, picked);
  const int x = obs_dim_ + goal_dim_;
  b.x.resize(static_cast<size_t>(n) * x);
  b.next_x.resize(static_cast<size_t>(n) * x);
  b.reward.resize(n);
  b.steps.resize(n);
  b.mask.resize(n);
  b.option.resize(n);
  for (int i = 0; i < n; ++i) {
    const float* start = rows_.row(picked[i]);
    const float* goal = start + obs_dim_;
    const float* rest = goal + goal_dim_;
    const float* end = rest + 2;
    std::copy_n(start, x, b.x.begin() + i * x);  // s_start, G
    std::copy_n(end, obs_dim_, b.next_x.begin() + i * x);
    std::copy_n(goal, goal_dim_, b.next_x.begin() + i * x + obs_dim_);
    b.option[i] = static_cast<int64_t>(rest[0]);
    b.reward[i] = rest[1];
    b.steps[i] = end[obs_dim_];
    b.mask[i] = end[obs_dim_ + 1];
  }
}

// ---- the agent -----------------------------------------------------------------------------

namespace {

EigenConfig eigen_config(const DcoConfig& d) {
  EigenConfig e;
  e.hidden = d.f_hidden;
  e.loss = d.f_loss;
  e.lr = d.f_lr;
  e.batches = d.f_batches;
  e.batch = d.f_batch;
  e.beta = d.f_beta;
  e.delta = d.f_delta;
  e.lower_quantile = d.lower_quantile;
  e.upper_quantile = d.upper_quantile;
  return e;
}

const hrl::TrainConfig& checked_dco(const hrl::TrainConfig& c) {
  const DcoConfig& d = c.section<DcoConfig>();
  if (d.high_batch > d.high_buffer)
    throw ConfigError(fmt::format("dco.high_batch = {} must fit in dco.high_buffer = {}", d.high_batch, d.high_buffer));
  if (d.option_batch > c.section<FlatConfig>().buffer_size)
    throw ConfigError(fmt::format("dco.option_batch = {} must fit in the shared replay (flat.buffer_size = {})",
                                  d.option_batch, c.section<FlatConfig>().buffer_size));
  for (const auto& [key, rows] : {std::pair{"f_window", d.f_window}, std::pair{"threshold_states", d.threshold_states}})
    if (rows > c.section<FlatConfig>().buffer_size)
      throw ConfigError(fmt::format("dco.{} = {} must fit in the shared replay (flat.buffer_size = {})", key,
                                    rows, c.section<FlatConfig>().buffer_size));
  if (d.lower_quantile > d.upper_quantile)
    throw ConfigError(fmt::format("dco.lower_quantile = {} must not exceed dco.upper_quantile = {}", d.lower_quantile,
                                  d.upper_quantile));
  return c;
}

// The states (first obs_dim columns) of n rows of width w.
void states_of(const std::vector<float>& rows, int n, int w, int obs_dim, std::vector<float>& out) {
  out.resize(static_cast<size_t>(n) * obs_dim);
  for (int i = 0; i < n; ++i)
    std::copy_n(rows.begin() + static_cast<size_t>(i) * w, obs_dim, out.begin() + static_cast<size_t>(i) * obs_dim);
}

// The created f_i as one representation: z = (f_1(s), ..., f_m(s)).
class DcoSpace final : public subgoal::Space {
 public:
  explicit DcoSpace(const Dco& agent) : a_(agent) {}
  std::string name() const override { return "dco f"; }
  int dim() const override { return a_.options_created(); }
  void encode(const float* obs, int n, float* out) const override {
    const int m = dim();
    std::vector<float> f(n);
    for (int i = 1; i <= m; ++i) {
      a_.eigenfunction(i).encode(obs, n, f.data());
      for (int r = 0; r < n; ++r) out[r * m + i - 1] = f[r];
    }
  }

 private:
  const Dco& a_;
};

}  // namespace

MemoryEstimate Dco::memory_estimate(const hrl::TrainConfig& c, const envs::EnvSpec& env) {
  const double s = double(env.observation.dim()), g = double(env.desired_goal.dim()), a = double(env.action.dim());
  const double steps = double(c.run.total_steps);
  const int k = c.section<DcoConfig>().num_options;
  MemoryEstimate e;
  e.nets("dco.f_hidden: eigenfunctions", s, c.section<DcoConfig>().f_hidden, 1, k);
  e.nets("dco.option_hidden: options' policies", s, c.section<DcoConfig>().option.hidden, 2 * a, k);
  e.nets("dco.option_hidden: options' Q networks", s + a, c.section<DcoConfig>().option.hidden, 1, 2 * k, 2 * k);
  e.nets("dco.high_hidden: the DQN over options", s + g, c.section<DcoConfig>().high_hidden, k + 1, 1, 1);
  e.replay("dco.high_buffer", MemoryEstimate::held(c.section<DcoConfig>().high_buffer, steps, 1), 2 * (s + g) + 3);
  return e;
}

Dco::Dco(hrl::TrainConfig config)
    : Agent(checked_dco(config)),
      obs_dim_(static_cast<int>(train_env_->spec().observation.dim())),
      goal_dim_(static_cast<int>(train_env_->spec().desired_goal.dim())),
      act_dim_(static_cast<int>(train_env_->spec().action.dim())),
      x_dim_(obs_dim_ + goal_dim_),
      action_max_(train_env_->spec().action_max),
      sac_rng_(stream_seed(config_.run.seed, 4)),
      flat_(obs_dim_, goal_dim_, act_dim_, action_max_, config_, init_rng_),
      option_replay_(config_.section<DcoConfig>().high_buffer, obs_dim_, goal_dim_),
      x_(x_dim_),
      next_x_(x_dim_),
      action_(act_dim_) {
  if (config_.env.goal_mode != "train")
    throw ConfigError("env.goal_mode: training needs 'train' (evaluation makes its own env)");
  const DcoConfig& d = config_.section<DcoConfig>();
  // Every option's networks now, from the init stream: creating an option later draws nothing.
  for (int i = 0; i < d.num_options; ++i) {
    Covering c;
    c.f = std::make_unique<Eigenfunction>(obs_dim_, eigen_config(d), init_rng_);
    c.sac = std::make_unique<rl::Sac>(obs_dim_, act_dim_, flat_.scale(), d.option, init_rng_);
    c.f->params().set_onednn(config_.run.onednn);
    c.sac->use_onednn(config_.run.onednn);
    c.sac->use_raw(config_.run.raw_passes);
    covering_.push_back(std::move(c));
  }
  q_ = std::make_unique<rl::Dqn>(
      x_dim_, num_options(),
      rl::DqnConfig{.hidden = d.high_hidden, .lr = d.high_lr, .tau = d.high_tau, .loss = d.high_loss}, init_rng_);
  q_->use_onednn(config_.run.onednn);
  space_ = std::make_unique<DcoSpace>(*this);
}

Dco::~Dco() = default;

long Dco::creation_step(int i) const {
  return config_.section<DcoConfig>().first_option_steps + static_cast<long>(i - 1) * config_.section<DcoConfig>().option_every_steps;
}

bool Dco::applicable(int option, std::span<const float> s) const {
  if (option == 0) return true;
  if (option > created_) return false;
  const Eigenfunction& f = *covering_[option - 1].f;
  return !f.terminal(f.value(s.data()));  // init_all: anywhere outside the termination set
}

bool Dco::option_ends(int option, int steps, std::span<const float> s) const {
  if (option == 0 || steps >= config_.section<DcoConfig>().max_option_steps) return true;
  const Eigenfunction& f = *covering_[option - 1].f;
  return f.terminal(f.value(s.data()));
}

void Dco::q_values(std::span<const float> x, std::vector<float>& out) const { q_->q_values(x, out); }

int Dco::choose(std::span<const float> x, double epsilon, Rng* rng) const {
  const std::span<const float> s = x.first(obs_dim_);
  const int m = num_options();
  if (rng && rng->uniform() < epsilon) {
    int count = 0;
    for (int o = 0; o < m; ++o) count += applicable(o, s);
    int pick = static_cast<int>(rng->below(count));
    for (int o = 0; o < m; ++o)
      if (applicable(o, s) && pick-- == 0) return o;
  }
  q_values(x, q_scratch_);
  int best = 0;
  for (int o = 1; o < m; ++o)
    if (applicable(o, s) && q_scratch_[o] > q_scratch_[best]) best = o;
  return best;
}

void Dco::option_action(int option, std::span<const float> x, bool deterministic, std::span<float> action) {
  if (option > 0) {
    covering_[option - 1].sac->act(x.first(obs_dim_), action, deterministic, sac_rng_);
  } else if (deterministic) {
    flat_.sac().act(x, action, /*deterministic=*/true, sac_rng_);
  } else {
    flat_.explore(x, env_steps_, action, explore_rng_, sac_rng_);
  }
}

void Dco::option_rewards(int i, const rl::TransitionReplay::Batch& batch, int n, std::vector<float>& states,
                         std::vector<float>& next_states, std::vector<float>& reward, std::vector<float>& mask) const {
  const Eigenfunction& f = *covering_[i - 1].f;
  states_of(batch.obs, n, x_dim_, obs_dim_, states);
  states_of(batch.next_obs, n, x_dim_, obs_dim_, next_states);
  std::vector<float> f_next(n);
  reward.resize(n);
  mask.resize(n);
  f.encode(states.data(), n, reward.data());
  f.encode(next_states.data(), n, f_next.data());
  const DcoConfig& d = config_.section<DcoConfig>();
  for (int r = 0; r < n; ++r) {
    reward[r] -= f_next[r];  // f(s) - f(s'): down the eigenfunction
    if (d.add_env_reward) reward[r] += batch.reward[r];
    mask[r] = d.option_done_at_termination && f.terminal(f_next[r]) ? 0.f : 1.f;
  }
}

rl::SacLosses Dco::update_option(int i) {
  const int n = config_.section<DcoConfig>().option_batch;
  flat_.replay().sample(n, replay_rng_, sampled_);
  option_rewards(i, sampled_, n, option_batch_.obs, option_batch_.next_obs, option_batch_.reward, option_batch_.mask);
  option_batch_.action = sampled_.action;
  ++option_updates_timed_;
  return covering_[i - 1].sac->update_sampled(option_batch_, n, sac_rng_, worker_.get());
}

Dco::HighLosses Dco::update_high() {
  const DcoConfig& d = config_.section<DcoConfig>();
  const int n = d.high_batch, m = num_options();
  option_replay_.sample(n, replay_rng_, high_batch_);
  auto view = [n](std::vector<float>& v, int64_t w) { return torch::from_blob(v.data(), {n, w}, torch::kFloat32); };
  const torch::Tensor x = view(high_batch_.x, x_dim_), next_x = view(high_batch_.next_x, x_dim_);
  // Which options may start at each row's state: o0, and the created ones outside their
  // termination sets.
  auto applicable_at = [&](const torch::Tensor& rows) {
    torch::Tensor a = torch::zeros({n, m}, torch::kBool);
    a.select(1, 0).fill_(true);
    const torch::Tensor s = rows.narrow(1, 0, obs_dim_).contiguous();
    for (int i = 1; i <= created_; ++i) {
      const Eigenfunction& f = *covering_[i - 1].f;
      a.select(1, i).copy_(f.f(s).squeeze(1) >= f.lower());
    }
    return a;
  };
  torch::Tensor y;
  double greedy_q = 0;
  {
    at::NoGradGuard no_grad;  // not InferenceMode: the loss's backward keeps y
    y = smdp_target(torch::from_blob(high_batch_.reward.data(), {n}), torch::from_blob(high_batch_.steps.data(), {n}),
                    torch::from_blob(high_batch_.mask.data(), {n}), q_->q_target(next_x), applicable_at(next_x),
                    d.high_gamma);
    // For the log: the greedy policy's value at the start states, max over applicable options.
    greedy_q = std::get<0>(q_->q(x).masked_fill(applicable_at(x).logical_not(), -1e30f).max(1))
                   .mean()
                   .item<double>();
  }
  const rl::Dqn::Losses l = q_->update(x, torch::from_blob(high_batch_.option.data(), {n, 1}, torch::kInt64), y);
  return {l.loss, l.q_mean, -greedy_q};
}

Eigenfunction::Stats Dco::create_option() {
  const DcoConfig& d = config_.section<DcoConfig>();
  Covering& c = covering_[created_];
  std::vector<float> s, next;
  rl::TransitionReplay::Batch window;  // up to f_window rows: freed again once f is trained
  flat_.replay().recent(d.f_window, window);
  const int w = static_cast<int>(window.reward.size());
  states_of(window.obs, w, x_dim_, obs_dim_, s);
  states_of(window.next_obs, w, x_dim_, obs_dim_, next);
  const Eigenfunction::Stats stats = c.f->train(s, next, replay_rng_);
  flat_.replay().recent(d.threshold_states, window);
  states_of(window.obs, static_cast<int>(window.reward.size()), x_dim_, obs_dim_, s);
  c.f->set_thresholds(s);
  ++created_;
  if (flat_.replay().size() >= d.option_batch)
    for (int u = 0; u < d.option_initial_updates; ++u) update_option(created_);
  return stats;
}

// One training episode, in the Trainer's shape (start, a step at a time, finish): an option
// runs until it ends (its termination rule, or the episode's end) and its run goes into the
// option replay; the primitive SAC, the options' SACs and the DQN learn beside the steps; the
// next covering option is made at its step.
class Dco::EpisodeRun {
 public:
  EpisodeRun(Dco& dco, EpisodeStats& stats, bool collect_only)
      : a_(dco), stats_(stats), d_(dco.config_.section<DcoConfig>()), learning_(!collect_only), start_(dco.x_dim_) {}

  void start(const envs::Obs& first) { a_.flat_.input(first, a_.x_); }

  // One env step; false once the episode is over.
  bool step() {
    Dco& a = a_;
    auto t0 = LoopClock::now();
    if (option_ < 0) begin_option();
    a.option_action(option_, a.x_, /*deterministic=*/false, a.action_);
    a.timers_.act += seconds_since(t0);
    if (learning_) learn();
    const auto [s, done] = a.flat_.step(*a.train_env_, a.x_, a.action_, a.next_x_, stats_, a.timers_);
    ++a.env_steps_;
    ret_ += discount_ * s.reward;  // R = sum_i gamma^i r_i (not the code's R + gamma^n + r, baselines.md 4.4)
    discount_ *= d_.high_gamma;
    ++steps_;
    const bool over = done || s.truncated;
    const std::span<const float> s_next(a.next_x_.data(), a.obs_dim_);
    if (over || a.option_ends(option_, steps_, s_next)) end_option(s_next, done);
    if (learning_ && a.created_ < d_.num_options && a.env_steps_ >= a.creation_step(a.created_ + 1)) {
      t0 = LoopClock::now();
      const Eigenfunction::Stats f = a.create_option();
      stats_.set("phi_loss", f.loss);
      stats_.set("phi_slowness", f.smoothness);
      stats_.set("phi_push", f.repulsion);
      stats_.add("phi_updates", d_.f_batches);
      a.timers_.phi_updates += d_.f_batches;
      a.timers_.phi_update += seconds_since(t0);
    }
    std::swap(a.x_, a.next_x_);
    return !over;
  }

  // The share of the episode's covering-option runs that reached their terminal set.
  void finish() {
    if (covering_runs_ > 0) stats_.set("subgoal_reach", static_cast<double>(reached_) / covering_runs_);
  }

 private:
  // The DQN's epsilon-greedy option at x (x = s + G), started here.
  void begin_option() {
    Dco& a = a_;
    option_ = a.choose(a.x_, option_epsilon(a.env_steps_, d_.epsilon_start, d_.epsilon_end, d_.epsilon_steps),
                       &a.explore_rng_);
    std::copy(a.x_.begin(), a.x_.end(), start_.begin());
    steps_ = 0;
    ret_ = 0;
    discount_ = 1;
  }

  // The updates beside this step: the primitive SAC's, the created options' SACs' every
  // option_update_every steps, the DQN's every high_update_every.
  void learn() {
    Dco& a = a_;
    a.flat_.update(stats_, a.timers_, a.replay_rng_, a.sac_rng_, a.worker_.get());
    if (a.created_ > 0 && a.env_steps_ % d_.option_update_every == 0 && a.flat_.replay().size() >= d_.option_batch) {
      const auto t0 = LoopClock::now();
      for (int i = 1; i <= a.created_; ++i) a.update_option(i);
      a.timers_.low_update += seconds_since(t0);
    }
    if (a.env_steps_ % d_.high_update_every == 0 && a.option_replay_.size() >= d_.high_batch) {
      const auto t0 = LoopClock::now();
      const HighLosses l = a.update_high();
      const double seen = stats_.get("high_updates");
      stats_.average("high_critic_loss", l.loss, seen);
      stats_.average("high_q", l.q_mean, seen);
      stats_.average("high_policy_loss", l.policy, seen);
      stats_.add("high_updates", 1);
      ++a.timers_.high_updates;
      a.timers_.high_update += seconds_since(t0);
    }
  }

  // The option's run, ended at s_next, into the option replay (mask 0 where the episode ended
  // in success).
  void end_option(std::span<const float> s_next, bool done) {
    Dco& a = a_;
    if (option_ > 0) {
      ++covering_runs_;
      reached_ += a.eigenfunction(option_).terminal(a.eigenfunction(option_).value(s_next.data()));
    }
    a.option_replay_.push({.start = std::span<const float>(start_.data(), a.obs_dim_),
                           .goal = std::span<const float>(start_.data() + a.obs_dim_, a.goal_dim_),
                           .end = s_next,
                           .option = option_,
                           .steps = steps_,
                           .reward = static_cast<float>(ret_),
                           .mask = done ? 0.f : 1.f});
    option_ = -1;
  }

  Dco& a_;
  EpisodeStats& stats_;
  const DcoConfig& d_;
  const bool learning_;
  // The running option: which (-1: none), its start state x, its steps and discounted return.
  int option_ = -1, steps_ = 0;
  double ret_ = 0, discount_ = 1;
  std::vector<float> start_;
  int covering_runs_ = 0, reached_ = 0;
};

void Dco::collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) {
  EpisodeRun run(*this, stats, collect_only);
  run.start(first);
  while (run.step()) {
  }
  run.finish();
}

// ---- evaluation ----------------------------------------------------------------------------

// The greedy hierarchy: the DQN's argmax over the applicable options, the option's mean action,
// the training run's termination rules.
class DcoPolicy final : public hrl::Agent::Policy {
 public:
  explicit DcoPolicy(Dco& agent) : a_(agent), x_(agent.x_dim_) {}
  void reset() override { option_ = -1; }
  bool act(const envs::Obs& obs, std::span<float> action) override {
    a_.flat_.input(obs, x_);
    if (option_ >= 0 && a_.option_ends(option_, steps_, obs.observation)) option_ = -1;
    const bool decision = option_ < 0;
    if (decision) {
      option_ = a_.choose(x_, 0.0, nullptr);
      steps_ = 0;
    }
    a_.option_action(option_, x_, /*deterministic=*/true, action);
    a_.flat_.to_env(action);
    ++steps_;
    return decision;
  }

 private:
  Dco& a_;
  std::vector<float> x_;
  int option_ = -1, steps_ = 0;
};

std::unique_ptr<hrl::Agent::Policy> Dco::greedy_policy() { return std::make_unique<DcoPolicy>(*this); }

int Dco::warmup_episodes() const { return flat_.warmup_episodes(train_env_->spec().max_episode_steps); }

double Dco::update_flops() const {
  const DcoConfig& d = config_.section<DcoConfig>();
  const double option_macs =
      covering_.empty() ? 0.0 : static_cast<double>(covering_[0].sac->macs_per_update_row());
  // A DQN update: the online and target forward passes and the online backward (twice the forward).
  return 2.0 * (static_cast<double>(config_.section<FlatConfig>().batch) * static_cast<double>(flat_.sac().macs_per_update_row()) *
                    static_cast<double>(timers_.low_updates) +
                static_cast<double>(d.option_batch) * option_macs * static_cast<double>(option_updates_timed_) +
                static_cast<double>(d.high_batch) * 4.0 * static_cast<double>(q_->macs()) *
                    static_cast<double>(timers_.high_updates));
}

void Dco::state(rl::StateIo& io) {
  io.dims("dco.dims", "obs/goal/action/options", {obs_dim_, goal_dim_, act_dim_, num_options()});
  run_state(io, "dco.counters", created_);
  io.check_range("dco.counters", "the covering options created", created_, 0, config_.section<DcoConfig>().num_options);
  io.rng("rng.sac", sac_rng_);
  flat_.state(io);
  for (int i = 1; i <= created_; ++i) {
    rl::StateIo f = io.scope(fmt::format("dco.option{}.f", i));
    covering_[i - 1].f->state(f);
    rl::StateIo sac = io.scope(fmt::format("dco.option{}.sac", i));
    covering_[i - 1].sac->state(sac);
  }
  rl::StateIo high = io.scope("dco.high");
  q_->state(high);
  rl::StateIo options = io.scope("dco.option_replay");
  option_replay_.state(options);
}

}  // namespace lesson::baselines
