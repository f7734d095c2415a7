#include "lesson/baselines/nor.h"

#include <c10/core/InferenceMode.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "lesson/baselines/flat_sac.h"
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

// One TD3 update's losses into an episode's running means (the actor's over its actor steps
// only, the last of which is kept for episodes without one).
void record(const rl::Td3Losses& l, double& actor, double& critic, double& q, int& updates, int& actor_steps,
            double& last_actor) {
  if (l.actor_step) {
    hrl::running_mean(actor, l.actor, actor_steps++);
    last_actor = actor;
  }
  hrl::running_mean(critic, l.critic, updates);
  hrl::running_mean(q, l.q_mean, updates);
  ++updates;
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
      init_rng_(stream_seed(config_.run.seed, 1)),
      explore_rng_(stream_seed(config_.run.seed, 2)),
      replay_rng_(stream_seed(config_.run.seed, 3)),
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
  worker_ = learner_worker(config_.run);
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
    record(l, stats.low_actor_loss, stats.low_critic_loss, stats.low_q, stats.low_updates, low_actor_steps_,
           last_actor_losses_[0]);
    ++timers_.low_updates;
    timers_.low_update += seconds_since(t);
  };
  auto repr_step = [&] {
    if (!repr_due) return;
    const auto t = LoopClock::now();
    const NorRepresentation::Stats r = repr_.learn(meta_batch_, repr_rng_);
    hrl::running_mean(stats.phi_loss, r.loss, stats.phi_updates);
    hrl::running_mean(stats.phi_slowness, r.close, stats.phi_updates);  // the attractive term
    hrl::running_mean(stats.phi_push, r.far, stats.phi_updates);        // the repulsive term
    ++stats.phi_updates;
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
  record(l, stats.high_policy_loss, stats.high_critic_loss, stats.high_q, stats.high_updates, high_actor_steps_,
         last_actor_losses_[1]);
  ++timers_.high_updates;
  timers_.high_update += seconds_since(t0);
}

EpisodeStats Nor::train_episode(bool collect_only) {
  EpisodeStats stats;
  stats.episode = episode_;
  const auto started = LoopClock::now();
  const NorConfig& n = config_.section<NorConfig>();
  const bool learning = !collect_only && episode_ >= n.initial_episodes;
  low_actor_steps_ = high_actor_steps_ = 0;
  auto t0 = LoopClock::now();
  envs::Obs obs = train_env_->reset();
  timers_.env += seconds_since(t0);
  const bool success_ends = train_env_->spec().success_ends_episode;
  std::vector<float> x_hi, x_lo, next_x_lo, action(act_dim_), g(z_dim_, 0.f), next_g(z_dim_), z(z_dim_), z_next(z_dim_);
  std::vector<float> pending(z_dim_), pair(2 * static_cast<size_t>(obs_dim_)), z_pair(2 * static_cast<size_t>(z_dim_));
  MetaReplay::Period period;
  auto begin_period = [&](const envs::Obs& o, std::span<const float> meta) {
    period.start = o.observation;
    period.goal = o.desired_goal;
    period.meta_action.assign(meta.begin(), meta.end());
    period.reward = 0;
    period.length = 0;
    period.states.assign(static_cast<size_t>(c_) * obs_dim_, 0.f);
    period.actions.assign(static_cast<size_t>(c_) * act_dim_, 0.f);
  };
  auto end_period = [&](const envs::Obs& o, bool done) {
    period.end = o.observation;
    period.mask = done ? 0.f : 1.f;
    meta_replay_.push(period);
  };
  double delta_sum = 0;
  int decisions = 0;
  // The first decision: the context stays zero for this step (baselines.md 3.4).
  high_input(obs, x_hi);
  meta_action(x_hi, /*explore=*/true, pending);
  begin_period(obs, pending);
  delta_sum += norm(pending);
  ++decisions;
  for (int t = 0;; ++t) {
    t0 = LoopClock::now();
    low_input(obs.observation, g, x_lo);
    low_.act(x_lo, action);
    const double sigma = n.low_noise * action_max_;
    for (float& a : action)
      a = static_cast<float>(std::clamp(a + sigma * explore_rng_.normal(), -action_max_, action_max_));
    timers_.act += seconds_since(t0);
    t0 = LoopClock::now();
    const envs::Step s = train_env_->step(action);
    timers_.env += seconds_since(t0);
    ++env_steps_;
    ++timers_.steps;
    std::copy(obs.observation.begin(), obs.observation.end(), period.states.begin() + period.length * obs_dim_);
    std::copy(action.begin(), action.end(), period.actions.begin() + period.length * act_dim_);
    ++period.length;
    period.reward += static_cast<float>(s.reward);
    stats.high_reward += s.reward;
    if (s.success) stats.train_success = 1;
    const bool done = s.success && success_ends;
    const bool over = done || s.truncated;
    // f(s_t) and f(s_t+1) with the same f (the one collecting), for the carried context.
    std::copy(obs.observation.begin(), obs.observation.end(), pair.begin());
    std::copy(s.obs->observation.begin(), s.obs->observation.end(), pair.begin() + obs_dim_);
    repr_.encode(pair.data(), 2, z_pair.data());
    std::copy_n(z_pair.begin(), z_dim_, z.begin());
    std::copy_n(z_pair.begin() + z_dim_, z_dim_, z_next.begin());
    // The next step's context: a new meta action at a period's end, the first one after step 0,
    // otherwise the carried one.
    const bool decision = !over && (t + 1) % c_ == 0;
    if (decision) {
      end_period(*s.obs, false);
      high_input(*s.obs, x_hi);
      meta_action(x_hi, /*explore=*/true, next_g);
      begin_period(*s.obs, next_g);
      delta_sum += norm(next_g);
      ++decisions;
    } else if (t == 0) {
      next_g = pending;
    } else {
      next_g = g;
      carry(next_g, z, z_next);
    }
    low_input(s.obs->observation, next_g, next_x_lo);
    low_replay_.push(x_lo, action, 0.f, next_x_lo, 1.f);  // the reward is recomputed at each update
    if (over) end_period(*s.obs, done);
    if (learning) update(stats, env_steps_ % n.high_update_every == 0);
    obs = *s.obs;
    g = next_g;
    if (over) break;
  }
  timers_.stepping += seconds_since(started);
  // An episode of fewer updates than the policy delay may hold no actor step: its actor losses
  // are the last ones taken.
  if (stats.low_updates > 0 && low_actor_steps_ == 0) stats.low_actor_loss = last_actor_losses_[0];
  if (stats.high_updates > 0 && high_actor_steps_ == 0) stats.high_policy_loss = last_actor_losses_[1];
  stats.delta_norm = delta_sum / decisions;
  finish_episode(stats);
  return stats;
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
  counters_state(io, "nor.counters");
  io.rng("rng.init", init_rng_);
  io.rng("rng.explore", explore_rng_);
  io.rng("rng.replay", replay_rng_);
  io.rng("rng.learn", learn_rng_);
  io.rng("rng.repr", repr_rng_);
  io.doubles("nor.last_actor_losses", last_actor_losses_);
  if (io.loading() && last_actor_losses_.size() != 2)
    throw rl::CorruptState("nor.last_actor_losses: expected 2 values");
  env_state(io);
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
