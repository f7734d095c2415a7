#include "lesson/hrl/trainer.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <thread>

#include "lesson/envs/nchain.h"
#include "lesson/io/archive.h"
#include "lesson/rl/serialize.h"
#include "lesson/subgoal/fixed_features.h"
#include "lesson/subgoal/slowness.h"
#include "lesson/util/distance.h"

namespace lesson::hrl {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Independent streams from one run seed.
uint64_t stream_seed(uint64_t seed, uint64_t stream) { return seed * 1000003ULL + stream; }

std::unique_ptr<envs::GoalEnv> make_run_env(const TrainConfig& c, const char* goal_mode) {
  envs::EnvOptions o = c.env;
  o.goal_mode = goal_mode;
  return envs::make_env(c.run.env, o);
}

// ||achieved - desired||, where the two are comparable (mazes); NaN otherwise (NChain).
double goal_distance(const envs::Obs& obs) {
  if (obs.achieved_goal.size() != obs.desired_goal.size()) return kNaN;
  return l2_distance(obs.achieved_goal, obs.desired_goal);
}

int replay_capacity(const LowSection& low, int T) {
  return low.buffer_episodes > 0 ? low.buffer_episodes : std::max(1, 1'000'000 / T);
}

}  // namespace

std::unique_ptr<subgoal::Space> make_space(const TrainConfig& c, int obs_dim, Rng& init_rng) {
  const std::string& m = c.phi.method;
  if (m == "lesson") {
    subgoal::SlownessConfig s = c.phi.slowness;
    s.c = c.high.c;  // the negative is s_{t+c}
    return std::make_unique<subgoal::Slowness>(obs_dim, s, init_rng);
  }
  if (m == "oracle") {
    if (c.run.env == "nchain" || c.run.env.ends_with("-img"))
      throw ConfigError(fmt::format(
          "phi.method = oracle needs the robot's x, y in the observation; {} does not have them",
          c.run.env));
    return std::make_unique<subgoal::FixedFeatures>("oracle", obs_dim, std::vector<int>{0, 1});
  }
  if (m == "lowest-bit")
    return std::make_unique<subgoal::FixedFeatures>("lowest-bit", obs_dim, std::vector<int>{0});
  // random-bit: one observation coordinate drawn once per run (spec 4.3).
  const int index = static_cast<int>(init_rng.below(obs_dim));
  return std::make_unique<subgoal::FixedFeatures>("random-bit", obs_dim, std::vector<int>{index});
}

Trainer::Trainer(TrainConfig config)
    : config_(std::move(config)),
      train_env_(make_run_env(config_, "train")),
      test_env_(make_run_env(config_, "eval")),
      obs_dim_(static_cast<int>(train_env_->spec().observation.dim())),
      goal_dim_(static_cast<int>(train_env_->spec().desired_goal.dim())),
      act_dim_(static_cast<int>(train_env_->spec().action.dim())),
      T_(train_env_->spec().max_episode_steps),
      action_max_(train_env_->spec().action_max),
      init_rng_(stream_seed(config_.run.seed, 1)),
      explore_rng_(stream_seed(config_.run.seed, 2)),
      replay_rng_(stream_seed(config_.run.seed, 3)),
      sac_rng_(stream_seed(config_.run.seed, 4)),
      space_(make_space(config_, obs_dim_, init_rng_)),
      k_(space_->dim()),
      low_replay_(replay_capacity(config_.low, T_),
                  {T_, obs_dim_, k_, act_dim_,
                   static_cast<int>(train_env_->spec().achieved_goal.dim())}),
      high_replay_(config_.high.buffer_size, obs_dim_ + goal_dim_, k_) {
  config_.validate(T_);
  // Both envs' streams start from the run seed, as the reference seeds both (env spec 10).
  train_env_->rng().reseed(config_.run.seed);
  test_env_->rng().reseed(config_.run.seed);
  if (!config_.eval.random_on_train_env) {
    random_env_ = make_run_env(config_, "train");
    random_env_->rng().reseed(stream_seed(config_.run.seed, 5));
  }
  low_ = std::make_unique<LowLevel>(obs_dim_, k_, act_dim_, action_max_, config_.low, init_rng_);
  rl::SacConfig high = config_.high.sac;
  if (config_.high.clamp_target) {
    high.target_low = -T_;
    high.target_high = 0.0;
  }
  high_ = std::make_unique<rl::Sac>(obs_dim_ + goal_dim_, k_, config_.high.abs_range, high, init_rng_);

  if (auto* slow = dynamic_cast<subgoal::Slowness*>(space_.get())) {
    slow->use_onednn(config_.run.onednn);
    slow->use_raw(config_.run.raw_passes);
  }
  low_->use_onednn(config_.run.onednn);
  // A second thread only where there is a second core: its hand-offs spin briefly.
  if (config_.run.learner_threads >= 2 && std::thread::hardware_concurrency() >= 2)
    worker_ = std::make_unique<concurrency::Worker>();
  low_->use_raw(config_.run.raw_passes, worker_.get());
  high_->use_raw(config_.run.raw_passes);
  high_->use_onednn(config_.run.onednn);

  episode_data_.resize(low_replay_.layout());
  x_.resize(obs_dim_ + goal_dim_);
  last_x_ = x_;
  delta_.resize(k_);
  last_delta_ = delta_;
  subgoal_.resize(k_);
  ag_.resize(k_);
  ag_next_.resize(k_);
  action_.resize(act_dim_);
  replay_action_.resize(act_dim_);
  step_reward_.resize(T_);
  step_success_.resize(T_);
}

Trainer::~Trainer() = default;

bool Trainer::phi_frozen() const {
  return low_frozen_ || (config_.phi.freeze_at_step > 0 && env_steps_ >= config_.phi.freeze_at_step);
}

void Trainer::high_input(const envs::Obs& obs, std::vector<float>& x) const {
  std::copy(obs.observation.begin(), obs.observation.end(), x.begin());  // s ⊕ G
  std::copy(obs.desired_goal.begin(), obs.desired_goal.end(), x.begin() + obs_dim_);
}

void Trainer::choose_subgoal(const std::vector<float>& x, std::span<const float> base) {
  if (episode_ < config_.high.random_episodes) {
    for (auto& d : delta_)
      d = static_cast<float>(explore_rng_.uniform(-config_.high.abs_range, config_.high.abs_range));
  } else {
    high_->act(x, delta_, /*deterministic=*/false, sac_rng_);
  }
  const double clip = config_.high.subgoal_clip;
  for (int j = 0; j < k_; ++j)
    subgoal_[j] = static_cast<float>(std::clamp<double>(base[j] + delta_[j], -clip, clip));
}

void Trainer::maybe_update_high(EpisodeStats& st, concurrency::Worker* worker) {
  if (high_replay_.size() <= config_.high.batch) return;
  const auto t0 = Clock::now();
  high_replay_.sample(config_.high.batch, replay_rng_, high_sampled_);
  const int64_t b = config_.high.batch;
  auto t = [b](std::vector<float>& v, int64_t w) {
    return torch::from_blob(v.data(), {b, w}, torch::kFloat32);
  };
  const rl::SacLosses l =
      config_.run.raw_passes
          ? high_->update_raw({high_sampled_.obs.data(), high_sampled_.action.data(),
                               high_sampled_.reward.data(), high_sampled_.next_obs.data(),
                               high_sampled_.mask.data(), static_cast<int>(b)},
                              sac_rng_, worker)
          : high_->update({t(high_sampled_.obs, obs_dim_ + goal_dim_), t(high_sampled_.action, k_),
                           t(high_sampled_.reward, 1), t(high_sampled_.next_obs, obs_dim_ + goal_dim_),
                           t(high_sampled_.mask, 1)},
                          sac_rng_);
  auto acc = [](double& mean, double v, int n) { mean = n == 0 ? v : mean + (v - mean) / (n + 1); };
  acc(st.high_critic_loss, l.critic, st.high_updates);
  acc(st.high_policy_loss, l.policy, st.high_updates);
  acc(st.high_q, l.q_mean, st.high_updates);
  ++st.high_updates;
  timers_.high_update += seconds_since(t0);
  ++timers_.high_updates;
}

void Trainer::learn_phi(EpisodeStats& st) {
  const auto t0 = Clock::now();
  const subgoal::UpdateStats u = space_->learn();
  auto acc = [&](double& mean, double v) {
    mean = st.phi_updates == 0 ? v : mean + (v - mean) / (st.phi_updates + 1);
  };
  acc(st.phi_loss, u.loss);
  acc(st.phi_slowness, u.slowness);
  acc(st.phi_push, u.push);
  acc(st.phi_hinge_active, u.hinge_active);
  ++st.phi_updates;
  timers_.phi_update += seconds_since(t0);
  ++timers_.phi_updates;
}

EpisodeStats Trainer::train_episode(bool collect_only) {
  EpisodeStats st;
  st.episode = episode_;
  low_->start_episode(episode_);
  const int c = config_.high.c;
  const auto& layout = low_replay_.layout();
  auto low_update = [&](int index) {
    const auto t0 = Clock::now();
    const rl::LowLosses l = low_->update(low_replay_, index, replay_rng_, sac_rng_);
    auto acc = [&](double& mean, double v) {
      mean = st.low_updates == 0 ? v : mean + (v - mean) / (st.low_updates + 1);
    };
    acc(st.low_actor_loss, l.actor);
    acc(st.low_critic_loss, l.critic);
    acc(st.low_q, l.q_mean);
    ++st.low_updates;
    timers_.low_update += seconds_since(t0);
    ++timers_.low_updates;
  };

  const auto t_episode = Clock::now();
  auto t_env = t_episode;
  const envs::Obs& first = train_env_->reset();
  timers_.env += seconds_since(t_env);
  const envs::Obs& obs = train_env_->obs();  // the env's buffer, refreshed in place each step
  if (goal_dim_ >= 2 && first.desired_goal[1] >= 8) ++furthest_task_episodes_;  // Quirk 6
  auto t_enc = Clock::now();
  space_->encode_one(obs.observation, ag_);
  timers_.phi_encode += seconds_since(t_enc);
  std::copy(obs.observation.begin(), obs.observation.end(), episode_data_.obs.begin());
  std::copy(obs.achieved_goal.begin(), obs.achieved_goal.end(), episode_data_.pos.begin());

  bool have_last = false, done = false;
  bool high_due = false, phi_pending = false;
  float last_reward = 0.f;
  double subgoal_distance_sum = 0;
  // Diagnostics (no effect on training): how far each interval asks to go and gets.
  double interval_start_distance = 0, reach_sum = 0, progress_sum = 0, delta_sum = 0;
  double phi_norm_sum = 0, phi_step_sum = 0;
  int intervals = 0;
  const bool phi_learns = space_->learnable();
  const bool low_learns_per_step =
      config_.low.update_every_step && !collect_only && !low_frozen_;

  // A step is three parts. The env part (the low-level action, the env step, the step's rows of
  // the episode) reads only the low actor, the subgoal and explore_rng_. The learner part (the
  // previous step's phi update, its batch already drawn; this interval's high-level update;
  // this step's phi batch; the paper's per-step low-level update) samples only episodes stored
  // before this one. The consume part encodes the new observation with phi as it is and keeps
  // the episode's statistics. Every stream is drawn in the same order however the parts are
  // spread over the two threads: the same run bit for bit.
  auto obs_row = [&](int t) {  // s_t as stored in the episode
    return std::span<const float>(episode_data_.obs.data() + static_cast<size_t>(t) * obs_dim_,
                                  obs_dim_);
  };
  auto act_part = [&](int t) {
    auto t_act = Clock::now();
    low_->act(obs_row(t), subgoal_, /*explore=*/!low_frozen_, explore_rng_, action_);
    timers_.act += seconds_since(t_act);
    replay_action_ = action_;
    train_env_->to_replay_action(replay_action_);  // Quirk Q2 (Point)
    std::copy(replay_action_.begin(), replay_action_.end(),
              episode_data_.action.begin() + t * act_dim_);
  };
  auto env_part = [&](int t) {
    const auto t0 = Clock::now();
    const envs::Step step = train_env_->step(action_);
    timers_.env += seconds_since(t0);
    step_reward_[t] = step.reward;
    step_success_[t] = step.success;
    std::copy(obs.observation.begin(), obs.observation.end(),
              episode_data_.obs.begin() + (t + 1) * obs_dim_);
    std::copy(obs.achieved_goal.begin(), obs.achieved_goal.end(),
              episode_data_.pos.begin() + (t + 1) * layout.pos_dim);
  };
  auto learner_part = [&](int t, concurrency::Worker* worker) {
    ++env_steps_;
    ++timers_.steps;
    const bool phi_due = phi_learns && !collect_only && episode_ > config_.phi.start_episode &&
                         !phi_frozen() && low_replay_.size() > 0;
    if (phi_pending) learn_phi(st);  // before its triplet buffer is drawn again
    if (high_due) maybe_update_high(st, worker);
    high_due = false;
    if (phi_due) space_->sample(low_replay_, replay_rng_);
    if (low_learns_per_step && low_replay_.size() > 0) low_update(t);
    phi_pending = phi_due;  // learnt beside the next env step: encode below uses phi as it was
  };
  auto consume_part = [&](int t) {
    if (step_success_[t]) {
      done = true;
      st.train_success = 1;
    }
    const auto t_code = Clock::now();
    space_->encode_one(obs_row(t + 1), ag_next_);
    timers_.phi_encode += seconds_since(t_code);
    if (!done) last_reward += static_cast<float>(step_reward_[t]);  // stops at the first success
    const double to_subgoal = l2_distance(ag_next_, subgoal_);
    subgoal_distance_sum += to_subgoal;
    phi_norm_sum += l2_norm(ag_);
    phi_step_sum += l2_distance(ag_next_, ag_);
    if ((t + 1) % c == 0 || t + 1 == T_) {  // the interval's last step
      reach_sum += to_subgoal <= config_.eval.reach_distance ? 1 : 0;
      progress_sum += interval_start_distance > 0 ? 1 - to_subgoal / interval_start_distance : 0;
    }
    st.high_reward += step_reward_[t];
    std::copy(ag_.begin(), ag_.end(), episode_data_.ag.begin() + t * k_);
    std::copy(subgoal_.begin(), subgoal_.end(), episode_data_.goal.begin() + t * k_);
    std::swap(ag_, ag_next_);
  };

  for (int t0 = 0; t0 < T_; t0 += c) {
    const int t1 = std::min(t0 + c, T_);
    high_input(obs, x_);
    if (have_last) high_replay_.push(last_x_, last_delta_, last_reward, x_, done ? 0.f : 1.f);
    auto t_act = Clock::now();
    choose_subgoal(x_, ag_);  // base: phi(s_t) from the previous step (Quirk 1b)
    timers_.act += seconds_since(t_act);
    interval_start_distance = l2_distance(ag_, subgoal_);
    delta_sum += l2_norm(delta_);
    ++intervals;
    last_x_ = x_;
    last_delta_ = delta_;
    last_reward = 0.f;
    done = false;
    have_last = true;
    high_due = !collect_only;

    if (worker_ == nullptr || low_learns_per_step) {
      // In step: the env part of step t beside its learner part (the next action may need the
      // low level's per-step update).
      for (int t = t0; t < t1; ++t) {
        act_part(t);
        concurrency::run_pair(worker_.get(), [&] { learner_part(t, worker_.get()); }, [&] { env_part(t); });
        consume_part(t);
      }
      continue;
    }
    // Pipelined: the worker runs the interval's env parts one after the other (nothing in
    // them waits for the learner), while this thread runs the learner parts and consumes each
    // step once it is published. The high-level update runs here on one thread.
    progress_.reset();
    worker_->submit([&] {
      try {
        for (int t = t0; t < t1; ++t) {
          act_part(t);
          env_part(t);
          progress_.publish(t + 1 - t0);
        }
      } catch (...) {
        progress_.abort();
        throw;
      }
    });
    try {
      for (int t = t0; t < t1; ++t) {
        learner_part(t, nullptr);
        if (!progress_.wait_for(t + 1 - t0)) break;  // the env part threw: rethrown below
        consume_part(t);
      }
    } catch (...) {
      try {
        worker_->wait();  // its job reads this frame: let it finish before unwinding
      } catch (...) {
      }
      throw;
    }
    worker_->wait();
  }
  if (phi_pending) learn_phi(st);
  timers_.stepping += seconds_since(t_episode);
  std::copy(ag_.begin(), ag_.end(), episode_data_.ag.begin() + T_ * k_);
  high_input(obs, x_);
  high_replay_.push(last_x_, last_delta_, last_reward, x_, done ? 0.f : 1.f);  // not terminal
  low_replay_.store(episode_data_);
  st.subgoal_distance = subgoal_distance_sum / T_;
  st.subgoal_reach = reach_sum / intervals;
  st.subgoal_progress = progress_sum / intervals;
  st.delta_norm = delta_sum / intervals;
  st.phi_norm = phi_norm_sum / T_;
  st.phi_step = phi_step_sum / T_;

  st.final_distance = goal_distance(obs);
  if (auto* chain = dynamic_cast<envs::NChain*>(train_env_.get())) st.coverage = chain->coverage();

  if (!low_frozen_ && !collect_only && !config_.low.update_every_step)
    for (int n = 0; n < config_.low.updates_per_episode; ++n) low_update(n);

  ++episode_;
  st.env_steps = env_steps_;
  return st;
}

bool Trainer::evaluation_due() const {
  const long e = episode_ - 1;  // the episode just trained
  return e > 0 && e % config_.eval.interval == 0;
}

bool Trainer::rollout(envs::GoalEnv& env, const std::function<void(const RolloutStep&)>& on_step) {
  const int c = config_.high.c;
  std::vector<float> x(obs_dim_ + goal_dim_), base(k_), delta(k_), goal(k_), action(act_dim_);
  std::vector<float> latent(k_);
  const double clip = config_.high.subgoal_clip;
  const int limit = env.spec().max_episode_steps;
  const envs::Obs& obs = env.reset();
  for (int t = 0; t < limit; ++t) {
    const bool decision = t % c == 0;
    if (decision) {
      high_input(obs, x);
      high_->act(x, delta, /*deterministic=*/true, sac_rng_);
      space_->encode_one(obs.observation, base);
      for (int j = 0; j < k_; ++j)
        goal[j] = static_cast<float>(std::clamp<double>(base[j] + delta[j], -clip, clip));
    }
    if (on_step) {
      space_->encode_one(obs.observation, latent);
      on_step({t, decision, obs.observation, obs.achieved_goal, latent, delta, goal});
    }
    low_->act(obs.observation, goal, /*explore=*/false, explore_rng_, action);
    const envs::Step s = env.step(action);
    // The rollout ends at the env's done (success for mazes) or the time limit; its success
    // is the success flag of that last step.
    if ((s.success && env.spec().success_ends_episode) || s.truncated) {
      if (on_step) {
        space_->encode_one(obs.observation, latent);
        on_step({t + 1, false, obs.observation, obs.achieved_goal, latent, delta, goal});
      }
      return s.success;
    }
  }
  return false;
}

Trainer::Evaluation Trainer::evaluate_success(envs::GoalEnv& env, int episodes) {
  int successes = 0;
  double distance = 0;
  for (int i = 0; i < episodes; ++i) {
    successes += rollout(env, {});
    distance += goal_distance(env.obs());
  }
  return {static_cast<double>(successes) / episodes, distance / episodes};
}

EvalStats Trainer::evaluate() {
  EvalStats e;
  e.episode = episode_ - 1;  // the episode after which it ran
  e.env_steps = env_steps_;
  const Evaluation hard = evaluate_success(*test_env_, config_.eval.episodes);
  const Evaluation random =
      evaluate_success(random_env_ ? *random_env_ : *train_env_, config_.eval.episodes);
  e.hard_success = hard.success;
  e.hard_final_distance = hard.final_distance;
  e.random_success = random.success;
  e.random_final_distance = random.final_distance;
  hard_success_log_.push_back(e.hard_success);
  if (config_.eval.early_stop && !low_frozen_) {
    const size_t n = std::min<size_t>(5, hard_success_log_.size());
    const double recent =
        std::accumulate(hard_success_log_.end() - n, hard_success_log_.end(), 0.0) / n;
    const long e_idx = episode_ - 1;
    if (recent >= 0.9 || (config_.eval.early_stop_episode > 0 && e_idx > config_.eval.early_stop_episode))
      low_frozen_ = true;  // phi and the low level stop learning; the low level acts greedily
  }
  return e;
}

int64_t Trainer::macs_low_update() const { return low_->macs_per_update(); }
int64_t Trainer::macs_high_update() const {
  return static_cast<int64_t>(config_.high.batch) * high_->macs_per_update_row();
}
int64_t Trainer::macs_phi_update() const {
  auto* s = dynamic_cast<const subgoal::Slowness*>(space_.get());
  return s ? s->macs_per_update() : 0;
}

// ---- checkpoints ---------------------------------------------------------------------------

void Trainer::save(io::Archive& ar) {
  const int64_t counters[4] = {episode_, env_steps_, furthest_task_episodes_, low_frozen_ ? 1 : 0};
  ar.put_i64s("trainer.counters", counters, 4);
  ar.put_doubles("trainer.hard_success_log", hard_success_log_.data(), hard_success_log_.size());
  const int64_t dims[5] = {obs_dim_, goal_dim_, act_dim_, k_, T_};
  ar.put_i64s("trainer.dims", dims, 5);
  rl::save_rng(ar, "rng.init", init_rng_);
  rl::save_rng(ar, "rng.explore", explore_rng_);
  rl::save_rng(ar, "rng.replay", replay_rng_);
  rl::save_rng(ar, "rng.sac", sac_rng_);
  rl::save_rng(ar, "rng.train_env", train_env_->rng());
  rl::save_rng(ar, "rng.test_env", test_env_->rng());
  if (random_env_) rl::save_rng(ar, "rng.random_env", random_env_->rng());
  const auto extra = train_env_->extra_state();
  ar.put_string("train_env.extra", std::string(extra.begin(), extra.end()));
  if (auto* f = dynamic_cast<subgoal::FixedFeatures*>(space_.get())) {
    std::vector<int64_t> idx(f->indices().begin(), f->indices().end());
    ar.put_i64s("phi.indices", idx.data(), idx.size());
  }
  space_->save(ar, "phi.");
  low_->save(ar, "low.");
  rl::save_params(ar, "high.policy", high_->policy_params());
  rl::save_params(ar, "high.critic", high_->critic_params());
  rl::save_params(ar, "high.critic_target", high_->target_params());
  rl::save_adam(ar, "high.policy_adam", high_->policy_optimizer());
  rl::save_adam(ar, "high.critic_adam", high_->critic_optimizer());

  // Replay buffers: only the stored part.
  const auto& l = low_replay_.layout();
  const int n = low_replay_.size();
  const int64_t low_counters[2] = {n, low_replay_.position()};
  ar.put_i64s("low_replay.counters", low_counters, 2);
  auto& lr = low_replay_;
  ar.put_floats("low_replay.obs", lr.obs_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.obs_dim);
  ar.put_floats("low_replay.ag", lr.ag_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.goal_dim);
  ar.put_floats("low_replay.goal", lr.goal_data().data(), static_cast<size_t>(n) * l.T * l.goal_dim);
  ar.put_floats("low_replay.action", lr.action_data().data(), static_cast<size_t>(n) * l.T * l.act_dim);
  ar.put_floats("low_replay.pos", lr.pos_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.pos_dim);
  const int64_t high_counters[2] = {high_replay_.size(), high_replay_.position()};
  ar.put_i64s("high_replay.counters", high_counters, 2);
  ar.put_floats("high_replay.data", high_replay_.data().data(),
                static_cast<size_t>(high_replay_.size()) * high_replay_.row_width());
}

void Trainer::load(const io::Archive& ar) {
  int64_t dims[5];
  ar.get_i64s("trainer.dims", dims, 5);
  if (dims[0] != obs_dim_ || dims[1] != goal_dim_ || dims[2] != act_dim_ || dims[3] != k_ || dims[4] != T_)
    throw std::runtime_error(fmt::format(
        "checkpoint was made for obs/goal/action/k/T = {}/{}/{}/{}/{}, this run has {}/{}/{}/{}/{}",
        dims[0], dims[1], dims[2], dims[3], dims[4], obs_dim_, goal_dim_, act_dim_, k_, T_));
  int64_t counters[4];
  ar.get_i64s("trainer.counters", counters, 4);
  episode_ = counters[0];
  env_steps_ = counters[1];
  furthest_task_episodes_ = counters[2];
  low_frozen_ = counters[3] != 0;
  hard_success_log_ = ar.doubles("trainer.hard_success_log");
  rl::load_rng(ar, "rng.init", init_rng_);
  rl::load_rng(ar, "rng.explore", explore_rng_);
  rl::load_rng(ar, "rng.replay", replay_rng_);
  rl::load_rng(ar, "rng.sac", sac_rng_);
  rl::load_rng(ar, "rng.train_env", train_env_->rng());
  rl::load_rng(ar, "rng.test_env", test_env_->rng());
  if (random_env_) rl::load_rng(ar, "rng.random_env", random_env_->rng());
  const std::string extra = ar.string("train_env.extra");
  train_env_->set_extra_state(std::vector<uint8_t>(extra.begin(), extra.end()));
  if (ar.has("phi.indices")) {
    const auto idx = ar.i64s("phi.indices");
    space_ = std::make_unique<subgoal::FixedFeatures>(space_->name(), obs_dim_,
                                                      std::vector<int>(idx.begin(), idx.end()));
  }
  space_->load(ar, "phi.");
  low_->load(ar, "low.");
  rl::load_params(ar, "high.policy", high_->policy_params());
  rl::load_params(ar, "high.critic", high_->critic_params());
  rl::load_params(ar, "high.critic_target", high_->target_params());
  rl::load_adam(ar, "high.policy_adam", high_->policy_optimizer());
  rl::load_adam(ar, "high.critic_adam", high_->critic_optimizer());

  int64_t lc[2];
  ar.get_i64s("low_replay.counters", lc, 2);
  const auto& l = low_replay_.layout();
  const int n = static_cast<int>(lc[0]);
  low_replay_.reserve_episodes(n);
  low_replay_.restore_counters(n, static_cast<int>(lc[1]));
  ar.get_floats("low_replay.obs", low_replay_.obs_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.obs_dim);
  ar.get_floats("low_replay.ag", low_replay_.ag_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.goal_dim);
  ar.get_floats("low_replay.goal", low_replay_.goal_data().data(), static_cast<size_t>(n) * l.T * l.goal_dim);
  ar.get_floats("low_replay.action", low_replay_.action_data().data(), static_cast<size_t>(n) * l.T * l.act_dim);
  ar.get_floats("low_replay.pos", low_replay_.pos_data().data(), static_cast<size_t>(n) * (l.T + 1) * l.pos_dim);
  int64_t hc[2];
  ar.get_i64s("high_replay.counters", hc, 2);
  high_replay_.restore_counters(static_cast<int>(hc[0]), static_cast<int>(hc[1]));
  ar.get_floats("high_replay.data", high_replay_.data().data(),
                static_cast<size_t>(hc[0]) * high_replay_.row_width());
}

void Trainer::load_transfer(const io::Archive& ar, bool with_low_critic) {
  space_->load(ar, "phi.");
  low_->load_transfer(ar, "low.", with_low_critic);
}

}  // namespace lesson::hrl
