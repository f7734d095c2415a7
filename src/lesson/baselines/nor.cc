#include "lesson/baselines/nor.h"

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

namespace {

NorReprConfig repr_config(const NorConfig& n) {
  NorReprConfig r;
  r.dim = n.dim;
  r.c = n.c;
  r.f_hidden = n.f_hidden;
  r.psi_hidden = n.psi_hidden;
  r.lr = n.repr_lr;
  r.batch = n.batch;
  r.tau = n.repr_tau;
  r.kappa = n.repr_kappa;
  r.memory = n.repr_memory;
  r.horizon_gamma = n.repr_horizon_gamma;
  return r;
}

// The log columns of one TD3 level.
struct LevelColumns {
  const char *actor, *critic, *q, *updates;
};
constexpr LevelColumns kLowColumns{"low_actor_loss", "low_critic_loss", "low_q", "low_updates"};
constexpr LevelColumns kHighColumns{"high_policy_loss", "high_critic_loss", "high_q", "high_updates"};

// One TD3 update's losses into an episode's running means (the actor's over its actor steps
// only, the last of which is kept for episodes without one).
void record(const rl::Td3Losses& l, io::Record& row, const LevelColumns& c, int& actor_steps, double& last_actor) {
  if (l.actor_step) {
    row.average(c.actor, l.actor, actor_steps++);
    last_actor = row.get(c.actor);
  }
  const double seen = row.get(c.updates);
  row.average(c.critic, l.critic, seen);
  row.average(c.q, l.q_mean, seen);
  row.add(c.updates, 1);
}

double norm(const std::vector<float>& v) {
  double s = 0;
  for (float x : v) s += static_cast<double>(x) * x;
  return std::sqrt(s);
}

torch::Tensor view(const std::vector<float>& v, int64_t rows, int64_t width) {
  return torch::from_blob(const_cast<float*>(v.data()), {rows, width}, torch::kFloat32);
}

// NOR's f, seen as a representation.
class NorSpace final : public subgoal::Space {
 public:
  explicit NorSpace(const NorRepresentation& r) : r_(r) {}
  std::string name() const override { return "nor f"; }
  int dim() const override { return r_.config().dim; }
  void encode(const float* obs, int n, float* out) const override { r_.encode(obs, n, out); }

 private:
  const NorRepresentation& r_;
};

}  // namespace

// ---- meta-transitions ----------------------------------------------------------------------

MetaReplay::MetaReplay(int capacity, int obs_dim, int goal_dim, int act_dim, int c, int k)
    : obs_dim_(obs_dim),
      goal_dim_(goal_dim),
      act_dim_(act_dim),
      c_(c),
      z_dim_(k),
      // start, goal, g, reward, end, mask, length, states, actions
      rows_(capacity, 2 * obs_dim + goal_dim + k + 3 + c * (obs_dim + act_dim)) {}

void MetaReplay::push(const Period& p) {
  float* row = rows_.push();
  row = std::copy(p.start.begin(), p.start.end(), row);
  row = std::copy(p.goal.begin(), p.goal.end(), row);
  row = std::copy(p.meta_action.begin(), p.meta_action.end(), row);
  *row++ = p.reward;
  row = std::copy(p.end.begin(), p.end.end(), row);
  *row++ = p.mask;
  *row++ = static_cast<float>(p.length);
  row = std::copy(p.states.begin(), p.states.end(), row);
  std::copy(p.actions.begin(), p.actions.end(), row);
}

void MetaReplay::sample(int n, Rng& rng, MetaBatch& b, rl::TransitionReplay::Batch& high,
                        std::vector<float>& meta_actions) const {
  std::vector<int> picked;
  rows_.sample(n, rng, picked, rl::SampleOrder::kShuffled);  // the loss pairs row b with row b - 1
  const int x = obs_dim_ + goal_dim_;
  b.n = n;
  b.start.resize(static_cast<size_t>(n) * obs_dim_);
  b.end.resize(static_cast<size_t>(n) * obs_dim_);
  b.states.resize(static_cast<size_t>(n) * c_ * obs_dim_);
  b.actions.resize(static_cast<size_t>(n) * c_ * act_dim_);
  b.length.resize(n);
  high.obs.resize(static_cast<size_t>(n) * x);
  high.next_obs.resize(static_cast<size_t>(n) * x);
  high.reward.resize(n);
  high.mask.resize(n);
  meta_actions.resize(static_cast<size_t>(n) * z_dim_);
  for (int i = 0; i < n; ++i) {
    const float* row = rows_.row(picked[i]);
    const float* start = row;
    const float* goal = start + obs_dim_;
    const float* g = goal + goal_dim_;
    const float reward = g[z_dim_];
    const float* end = g + z_dim_ + 1;
    const float mask = end[obs_dim_];
    const float stored = end[obs_dim_ + 1];
    if (!(stored >= 1 && stored <= c_))
      throw rl::CorruptState(fmt::format("nor.meta_replay: a period of length {} (c = {})", stored, c_));
    const int length = static_cast<int>(stored);
    const float* states = end + obs_dim_ + 2;
    const float* actions = states + c_ * obs_dim_;
    std::copy_n(start, obs_dim_, b.start.begin() + i * obs_dim_);
    std::copy_n(end, obs_dim_, b.end.begin() + i * obs_dim_);
    std::copy_n(states, c_ * obs_dim_, b.states.begin() + static_cast<size_t>(i) * c_ * obs_dim_);
    std::copy_n(actions, c_ * act_dim_, b.actions.begin() + static_cast<size_t>(i) * c_ * act_dim_);
    b.length[i] = length;
    std::copy_n(start, obs_dim_, high.obs.begin() + i * x);
    std::copy_n(goal, goal_dim_, high.obs.begin() + i * x + obs_dim_);
    std::copy_n(end, obs_dim_, high.next_obs.begin() + i * x);
    std::copy_n(goal, goal_dim_, high.next_obs.begin() + i * x + obs_dim_);
    high.reward[i] = reward;
    high.mask[i] = mask;
    std::copy_n(g, z_dim_, meta_actions.begin() + i * z_dim_);
  }
}

// ---- the agent -----------------------------------------------------------------------------

namespace {

const hrl::TrainConfig& checked(const hrl::TrainConfig& c) {
  for (const auto& [key, hidden] : {std::pair{"nor.low_hidden", &c.section<NorConfig>().low.hidden}, std::pair{"nor.high_hidden", &c.section<NorConfig>().high.hidden}})
    if (hidden->size() < 2)
      throw ConfigError(fmt::format("{}: TD3's critics need two hidden layers or more (the action enters the "
                                    "first two); got {}", key, hidden->size()));
  return c;
}

}  // namespace

MemoryEstimate Nor::memory_estimate(const hrl::TrainConfig& c, const envs::EnvSpec& env) {
  const double s = double(env.observation.dim()), g = double(env.desired_goal.dim()), a = double(env.action.dim());
  const double steps = double(c.run.total_steps);
  const double z = c.section<NorConfig>().dim;
  MemoryEstimate e;
  e.nets("nor.high_hidden: actor and critics", s + g, c.section<NorConfig>().high.hidden, z, 3, 3);
  e.nets("nor.low_hidden: actor and critics", s + z, c.section<NorConfig>().low.hidden, a, 3, 3);
  e.nets("nor.f_hidden", s, c.section<NorConfig>().f_hidden, z, 1, 1);
  e.nets("nor.psi_hidden", s + a, c.section<NorConfig>().psi_hidden, z, 1, 1);
  e.replay("nor.low_buffer", MemoryEstimate::held(c.section<NorConfig>().low_buffer, steps, 1), 2 * s + a + z + 2);
  e.replay("nor.meta_buffer", MemoryEstimate::held(c.section<NorConfig>().meta_buffer, steps, 1.0 / c.section<NorConfig>().c),
           c.section<NorConfig>().c * (s + a) + 2 * (s + g) + z + 2);
  return e;
}

Nor::Nor(hrl::TrainConfig config)
    : Agent(checked(config)),
      obs_dim_(static_cast<int>(train_env_->spec().observation.dim())),
      goal_dim_(static_cast<int>(train_env_->spec().desired_goal.dim())),
      act_dim_(static_cast<int>(train_env_->spec().action.dim())),
      c_(config_.section<NorConfig>().c),
      z_dim_(config_.section<NorConfig>().dim),
      action_max_(train_env_->spec().action_max),
      learn_rng_(stream_seed(config_.run.seed, 4)),
      repr_rng_(stream_seed(config_.run.seed, 6)),
      repr_(obs_dim_, act_dim_, repr_config(config_.section<NorConfig>()), init_rng_),
      low_(obs_dim_ + z_dim_, act_dim_, action_max_, config_.section<NorConfig>().low, init_rng_),
      high_(obs_dim_ + goal_dim_, z_dim_, config_.section<NorConfig>().high_range, config_.section<NorConfig>().high, init_rng_),
      low_replay_(config_.section<NorConfig>().low_buffer, obs_dim_ + z_dim_, act_dim_),
      meta_replay_(config_.section<NorConfig>().meta_buffer, obs_dim_, goal_dim_, act_dim_, c_, z_dim_) {
  if (config_.env.goal_mode != "train")
    throw ConfigError("env.goal_mode: training needs 'train' (evaluation makes its own env)");
  const int T = train_env_->spec().max_episode_steps;
  if (c_ >= T) throw ConfigError(fmt::format("nor.c = {} must be below the episode length {}", c_, T));
  low_.use_onednn(config_.run.onednn);
  high_.use_onednn(config_.run.onednn);
  repr_.params().set_onednn(config_.run.onednn);
  space_ = std::make_unique<NorSpace>(repr_);
}

Nor::~Nor() = default;

void Nor::low_input(std::span<const float> s, std::span<const float> g, std::vector<float>& x) const {
  x.resize(obs_dim_ + z_dim_);
  std::copy(s.begin(), s.end(), x.begin());
  std::copy(g.begin(), g.end(), x.begin() + obs_dim_);
}

void Nor::high_input(const envs::Obs& obs, std::vector<float>& x) const {
  x.resize(obs_dim_ + goal_dim_);
  std::copy(obs.observation.begin(), obs.observation.end(), x.begin());
  std::copy(obs.desired_goal.begin(), obs.desired_goal.end(), x.begin() + obs_dim_);
}

void Nor::carry(std::span<float> g, std::span<const float> z, std::span<const float> z_next) {
  for (size_t i = 0; i < g.size(); ++i) g[i] += z[i] - z_next[i];
}

void Nor::meta_action(std::span<const float> x, bool explore, std::span<float> g) {
  const double range = config_.section<NorConfig>().high_range;
  if (explore && episode_ < config_.section<NorConfig>().random_episodes) {
    for (float& v : g) v = static_cast<float>(explore_rng_.uniform(-range, range));
    return;
  }
  high_.act(x, g);
  if (!explore) return;
  for (float& v : g)
    v = static_cast<float>(std::clamp(v + config_.section<NorConfig>().high_noise * explore_rng_.normal(), -range, range));
}

void Nor::low_rewards(const std::vector<float>& x, const std::vector<float>& next_x, int n,
                      std::vector<float>& out) const {
  c10::InferenceMode guard;
  const int w = obs_dim_ + z_dim_;
  const torch::Tensor s = view(x, n, w), next = view(next_x, n, w);
  const torch::Tensor z = repr_.f(s.narrow(1, 0, obs_dim_).contiguous());
  const torch::Tensor z_next = repr_.f(next.narrow(1, 0, obs_dim_).contiguous());
  const torch::Tensor g = s.narrow(1, obs_dim_, z_dim_);
  const torch::Tensor r = -((z_next - z - g).pow(2).sum(1) + 1e-10).sqrt();
  out.assign(r.data_ptr<float>(), r.data_ptr<float>() + n);
}

void Nor::correct_goals(const MetaBatch& b, std::vector<float>& meta_actions, Rng& rng) const {
  c10::InferenceMode guard;
  const int n = b.n, c = c_, k = z_dim_, candidates = config_.section<NorConfig>().correction_samples + 2;
  const double range = config_.section<NorConfig>().high_range, sigma = 0.5 * range;
  const torch::Tensor z_start = repr_.f(view(b.start, n, obs_dim_));
  const torch::Tensor z_end = repr_.f(view(b.end, n, obs_dim_));
  const torch::Tensor z_states = repr_.f(view(b.states, static_cast<int64_t>(n) * c, obs_dim_)).view({n, c, k});
  // Candidates [n, m, k]: the original, the mean and draws around it (both clipped).
  const torch::Tensor mean = z_end - z_start;
  torch::Tensor cand = torch::empty({n, candidates, k});
  {
    float* out = cand.data_ptr<float>();
    const float* mu = mean.contiguous().data_ptr<float>();
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < candidates; ++j)
        for (int d = 0; d < k; ++d) {
          // The original first, so that it wins ties (argmax keeps the first maximum).
          double v;
          if (j == 0) v = meta_actions[i * k + d];
          else if (j == 1) v = mu[i * k + d];
          else v = mu[i * k + d] + sigma * rng.normal();
          if (j > 0) v = std::clamp(v, -range, range);
          out[(i * candidates + j) * k + d] = static_cast<float>(v);
        }
  }
  // Each candidate's contexts along the period, g_i = g + f(s_start) - f(s_i), and the squared
  // error of the low actor's actions under them against the actions taken, over the period's
  // own steps. One candidate at a time keeps the actor's activations small (n * c rows).
  const torch::Tensor offsets = z_start.view({n, 1, k}) - z_states;  // [n, c, k]
  const torch::Tensor states = view(b.states, static_cast<int64_t>(n) * c, obs_dim_);
  const torch::Tensor taken = view(b.actions, n, static_cast<int64_t>(c) * act_dim_).view({n, c, act_dim_});
  torch::Tensor live = torch::zeros({n, c, 1});
  {
    float* l = live.data_ptr<float>();
    for (int i = 0; i < n; ++i) std::fill_n(l + i * c, b.length[i], 1.f);
  }
  torch::Tensor score = torch::empty({n, candidates});
  auto score_candidates = [&](int begin, int end) {
    c10::InferenceMode thread_guard;  // per thread
    for (int j = begin; j < end; ++j) {
      const torch::Tensor contexts = cand.select(1, j).view({n, 1, k}) + offsets;
      const torch::Tensor x = torch::cat({states, contexts.reshape({-1, k})}, 1);
      const torch::Tensor predicted = low_.actor(x).view({n, c, act_dim_});
      score.select(1, j).copy_(-((taken - predicted).pow(2) * live).sum({1, 2}));
    }
  };
  // Each candidate's score is its own column: with a worker, the second half on its thread.
  const int half = candidates / 2;
  concurrency::run_pair(
      worker_.get(), [&] { score_candidates(0, half); }, [&] { score_candidates(half, candidates); });
  const torch::Tensor best = score.argmax(1);
  const int64_t* pick = best.data_ptr<int64_t>();
  const float* cands = cand.data_ptr<float>();
  for (int i = 0; i < n; ++i)
    std::copy_n(cands + (i * candidates + pick[i]) * k, k, meta_actions.begin() + i * k);
}

void Nor::update(EpisodeStats& stats, bool high_due) {
  const NorConfig& n = config_.section<NorConfig>();
  const bool low_due = low_replay_.size() >= n.batch, repr_due = meta_replay_.size() >= n.batch;
  // Both batches first, in the order of replay_rng_'s draws: the low level's, with its rewards
  // from f as it is before this step's representation update, then the representation's.
  auto t0 = LoopClock::now();
  if (low_due) {
    low_replay_.sample(n.batch, replay_rng_, low_batch_);
    low_rewards(low_batch_.obs, low_batch_.next_obs, n.batch, low_batch_.reward);
  }
  timers_.low_update += seconds_since(t0);
  t0 = LoopClock::now();
  if (repr_due) meta_replay_.sample(n.batch, replay_rng_, meta_batch_, high_batch_, meta_actions_);
  timers_.phi_update += seconds_since(t0);
  // The low level's TD3 step and the representation's step touch disjoint state (networks,
  // optimizers, streams, stats fields), so they may run side by side.
  auto low_step = [&] {
    if (!low_due) return;
    const auto t = LoopClock::now();
    const int w = obs_dim_ + z_dim_;
    const rl::Td3Losses l = low_.update({view(low_batch_.obs, n.batch, w), view(low_batch_.action, n.batch, act_dim_),
                                         view(low_batch_.reward, n.batch, 1), view(low_batch_.next_obs, n.batch, w),
                                         view(low_batch_.mask, n.batch, 1)},
                                        learn_rng_);
    record(l, stats, kLowColumns, low_actor_steps_, last_actor_losses_[0]);
    ++timers_.low_updates;
    timers_.low_update += seconds_since(t);
  };
  auto repr_step = [&] {
    if (!repr_due) return;
    const auto t = LoopClock::now();
    const NorRepresentation::Stats r = repr_.learn(meta_batch_, repr_rng_);
    const double seen = stats.get("phi_updates");
    stats.average("phi_loss", r.loss, seen);
    stats.average("phi_slowness", r.close, seen);  // the attractive term
    stats.average("phi_push", r.far, seen);        // the repulsive term
    stats.add("phi_updates", 1);
    ++timers_.phi_updates;
    timers_.phi_update += seconds_since(t);
  };
  concurrency::run_pair(worker_.get(), low_step, repr_step);
  if (!repr_due || !high_due) return;
  t0 = LoopClock::now();
  meta_replay_.sample(n.batch, replay_rng_, meta_batch_, high_batch_, meta_actions_);
  if (n.off_policy_correction) correct_goals(meta_batch_, meta_actions_, repr_rng_);
  const int x = obs_dim_ + goal_dim_;
  const rl::Td3Losses l = high_.update({view(high_batch_.obs, n.batch, x), view(meta_actions_, n.batch, z_dim_),
                                        view(high_batch_.reward, n.batch, 1), view(high_batch_.next_obs, n.batch, x),
                                        view(high_batch_.mask, n.batch, 1)},
                                       learn_rng_);
  record(l, stats, kHighColumns, high_actor_steps_, last_actor_losses_[1]);
  ++timers_.high_updates;
  timers_.high_update += seconds_since(t0);
}

// One training episode, in the Trainer's shape (start, a step at a time, finish): the low
// level acts on the carried context, every c steps the high level picks a new meta action,
// each period goes into the meta replay at its end, and the updates run beside the steps.
class Nor::EpisodeRun {
 public:
  EpisodeRun(Nor& nor, EpisodeStats& stats, bool collect_only)
      : a_(nor),
        stats_(stats),
        n_(nor.config_.section<NorConfig>()),
        learning_(!collect_only && nor.episode_ >= n_.initial_episodes),
        success_ends_(nor.train_env_->spec().success_ends_episode),
        action_(nor.act_dim_),
        g_(nor.z_dim_, 0.f),
        next_g_(nor.z_dim_),
        z_(nor.z_dim_),
        z_next_(nor.z_dim_),
        pending_(nor.z_dim_),
        pair_(2 * static_cast<size_t>(nor.obs_dim_)),
        z_pair_(2 * static_cast<size_t>(nor.z_dim_)) {
    a_.low_actor_steps_ = a_.high_actor_steps_ = 0;
  }

  // The first decision: the context stays zero for this step (baselines.md 3.4); its meta
  // action becomes the context after it.
  void start(const envs::Obs& first) {
    obs_ = first;
    decide(obs_, pending_);
  }

  // Env step t; false once the episode is over.
  bool step(int t) {
    Nor& a = a_;
    const int d = a.obs_dim_, k = a.z_dim_;
    auto t0 = LoopClock::now();
    a.low_input(obs_.observation, g_, x_lo_);
    a.low_.act(x_lo_, action_);
    const double sigma = n_.low_noise * a.action_max_;
    for (float& u : action_)
      u = static_cast<float>(std::clamp(u + sigma * a.explore_rng_.normal(), -a.action_max_, a.action_max_));
    a.timers_.act += seconds_since(t0);
    t0 = LoopClock::now();
    const envs::Step s = a.train_env_->step(action_);
    a.timers_.env += seconds_since(t0);
    ++a.env_steps_;
    ++a.timers_.steps;
    std::copy(obs_.observation.begin(), obs_.observation.end(), period_.states.begin() + period_.length * d);
    std::copy(action_.begin(), action_.end(), period_.actions.begin() + period_.length * a.act_dim_);
    ++period_.length;
    period_.reward += static_cast<float>(s.reward);
    stats_.add("high_reward", s.reward);
    if (s.success) stats_.set("train_success", 1);
    const bool done = s.success && success_ends_;
    const bool over = done || s.truncated;
    // f(s_t) and f(s_t+1) with the same f (the one collecting), for the carried context.
    std::copy(obs_.observation.begin(), obs_.observation.end(), pair_.begin());
    std::copy(s.obs->observation.begin(), s.obs->observation.end(), pair_.begin() + d);
    a.repr_.encode(pair_.data(), 2, z_pair_.data());
    std::copy_n(z_pair_.begin(), k, z_.begin());
    std::copy_n(z_pair_.begin() + k, k, z_next_.begin());
    // The next step's context: a new meta action at a period's end, the first one after step 0,
    // otherwise the carried one.
    if (!over && (t + 1) % a.c_ == 0) {
      end_period(*s.obs, false);
      decide(*s.obs, next_g_);
    } else if (t == 0) {
      next_g_ = pending_;
    } else {
      next_g_ = g_;
      carry(next_g_, z_, z_next_);
    }
    a.low_input(s.obs->observation, next_g_, next_x_lo_);
    a.low_replay_.push(x_lo_, action_, 0.f, next_x_lo_, 1.f);  // the reward is recomputed at each update
    if (over) end_period(*s.obs, done);
    if (learning_) a.update(stats_, a.env_steps_ % n_.high_update_every == 0);
    obs_ = *s.obs;
    g_ = next_g_;
    return !over;
  }

  // An episode of fewer updates than the policy delay may hold no actor step: its actor
  // losses are the last ones taken.
  void finish() {
    if (stats_.get("low_updates") > 0 && a_.low_actor_steps_ == 0) stats_.set("low_actor_loss", a_.last_actor_losses_[0]);
    if (stats_.get("high_updates") > 0 && a_.high_actor_steps_ == 0)
      stats_.set("high_policy_loss", a_.last_actor_losses_[1]);
    stats_.set("delta_norm", delta_sum_ / decisions_);
  }

 private:
  // A meta action g at o (exploring), which opens a period.
  void decide(const envs::Obs& o, std::vector<float>& g) {
    a_.high_input(o, x_hi_);
    a_.meta_action(x_hi_, /*explore=*/true, g);
    period_.start = o.observation;
    period_.goal = o.desired_goal;
    period_.meta_action.assign(g.begin(), g.end());
    period_.reward = 0;
    period_.length = 0;
    period_.states.assign(static_cast<size_t>(a_.c_) * a_.obs_dim_, 0.f);
    period_.actions.assign(static_cast<size_t>(a_.c_) * a_.act_dim_, 0.f);
    delta_sum_ += norm(g);
    ++decisions_;
  }
  void end_period(const envs::Obs& o, bool done) {
    period_.end = o.observation;
    period_.mask = done ? 0.f : 1.f;
    a_.meta_replay_.push(period_);
  }

  Nor& a_;
  EpisodeStats& stats_;
  const NorConfig& n_;
  const bool learning_, success_ends_;
  envs::Obs obs_;  // s_t
  std::vector<float> x_hi_, x_lo_, next_x_lo_, action_, g_, next_g_, z_, z_next_, pending_, pair_, z_pair_;
  MetaReplay::Period period_;
  double delta_sum_ = 0;
  int decisions_ = 0;
};

void Nor::collect(const envs::Obs& first, EpisodeStats& stats, bool collect_only) {
  EpisodeRun run(*this, stats, collect_only);
  run.start(first);
  for (int t = 0; run.step(t); ++t) {
  }
  run.finish();
}

// ---- evaluation ----------------------------------------------------------------------------

// The greedy hierarchy: the high level's mean every c steps, the low level's mean on the carried
// context, the same zero first-step context as in training.
class NorPolicy final : public hrl::Agent::Policy {
 public:
  explicit NorPolicy(Nor& agent)
      : a_(agent), g_(agent.z_dim_), pending_(agent.z_dim_), z_(agent.z_dim_), z_next_(agent.z_dim_), subgoal_(agent.z_dim_) {}
  void reset() override { t_ = 0; }
  bool act(const envs::Obs& obs, std::span<float> action) override {
    bool decision = false;
    a_.repr_.encode(obs.observation.data(), 1, z_next_.data());
    if (t_ == 0) {
      std::fill(g_.begin(), g_.end(), 0.f);
      decide(obs, pending_);
      decision = true;
    } else if (t_ % a_.c_ == 0) {
      decide(obs, g_);
      decision = true;
    } else if (t_ == 1) {
      g_ = pending_;
    } else {
      Nor::carry(g_, z_, z_next_);
    }
    z_ = z_next_;
    a_.low_input(obs.observation, g_, x_);
    a_.low_.act(x_, action);
    ++t_;
    return decision;
  }
  void latent(const envs::Obs& obs, std::vector<float>& out) const override {
    out.resize(a_.z_dim_);
    a_.repr_.encode(obs.observation.data(), 1, out.data());
  }
  const std::vector<float>& delta() const override { return delta_; }
  const std::vector<float>& subgoal() const override { return subgoal_; }

 private:
  void decide(const envs::Obs& obs, std::vector<float>& g) {
    a_.high_input(obs, x_hi_);
    a_.meta_action(x_hi_, /*explore=*/false, g);
    delta_ = g;
    for (int i = 0; i < a_.z_dim_; ++i) subgoal_[i] = z_next_[i] + g[i];
  }
  Nor& a_;
  int t_ = 0;
  std::vector<float> g_, pending_, z_, z_next_, subgoal_, delta_, x_, x_hi_;
};

std::unique_ptr<hrl::Agent::Policy> Nor::greedy_policy() { return std::make_unique<NorPolicy>(*this); }

int Nor::warmup_episodes() const { return config_.section<NorConfig>().initial_episodes + 1; }

double Nor::update_flops() const {
  const double b = config_.section<NorConfig>().batch;
  return 2.0 * b *
         (static_cast<double>(low_.macs_per_update_row()) * static_cast<double>(timers_.low_updates) +
          static_cast<double>(high_.macs_per_update_row()) * static_cast<double>(timers_.high_updates));
}

void Nor::state(rl::StateIo& io) {
  io.dims("nor.dims", "obs/goal/action/c/k", {obs_dim_, goal_dim_, act_dim_, c_, z_dim_});
  run_state(io, "nor.counters");
  io.rng("rng.learn", learn_rng_);
  io.rng("rng.repr", repr_rng_);
  io.doubles("nor.last_actor_losses", last_actor_losses_);
  if (io.loading() && last_actor_losses_.size() != 2)
    throw rl::CorruptState("nor.last_actor_losses: expected 2 values");
  rl::StateIo repr = io.scope("nor.repr");
  repr_.state(repr);
  rl::StateIo low = io.scope("nor.low");
  low_.state(low);
  rl::StateIo high = io.scope("nor.high");
  high_.state(high);
  rl::StateIo low_replay = io.scope("nor.low_replay");
  low_replay_.state(low_replay);
  rl::StateIo meta_replay = io.scope("nor.meta_replay");
  meta_replay_.state(meta_replay);
}

}  // namespace lesson::baselines
