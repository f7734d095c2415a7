#include "lesson/hrl/low_level.h"

#include <algorithm>
#include <cmath>

#include "lesson/rl/tensor_util.h"
#include "lesson/subgoal/space.h"
#include "lesson/util/distance.h"

namespace lesson::hrl {

double decayed_lr(double base, long episode, int every) {
  if (every <= 0 || episode <= 0) return base;
  return base * std::pow(0.5, static_cast<double>(episode / every));
}

LowReward low_reward(std::span<const float> next_ag, std::span<const float> goal, double coeff,
                     double done_distance) {
  const double dist = l2_distance(next_ag, goal);
  return {static_cast<float>(-coeff * dist), dist > done_distance ? 1.f : 0.f};
}

void LowLevel::build_batch(const rl::EpisodeReplay& replay, Rng& rng) {
  const int b = config_.batch;
  replay.sample_transitions(b, rng, sampled_, fresh_phi_ ? fresh_c_ : 0);
  reward_.resize(b);
  not_done_.resize(b);
  const size_t k = goal_dim_;
  if (fresh_phi_) {
    fresh_phi_->encode(sampled_.next_obs.data(), b, sampled_.next_ag.data());
    fresh_base_.resize(sampled_.goal.size());
    fresh_phi_->encode(sampled_.decision_obs.data(), b, fresh_base_.data());
    for (size_t j = 0; j < sampled_.goal.size(); ++j)
      sampled_.goal[j] = static_cast<float>(std::clamp(
          static_cast<double>(fresh_base_[j]) + (sampled_.goal[j] - sampled_.decision_ag[j]),
          -fresh_clip_, fresh_clip_));
  }
  for (int i = 0; i < b; ++i) {
    const LowReward r = low_reward({sampled_.next_ag.data() + i * k, k},
                                   {sampled_.goal.data() + i * k, k}, config_.reward_coeff,
                                   config_.done_distance);
    reward_[i] = r.reward;
    not_done_[i] = r.not_done;
  }
}

std::unique_ptr<LowLevel> make_low_level(int obs_dim, int goal_dim, int act_dim, double action_max,
                                         const LowSection& config, Rng& init_rng) {
  if (config.algo == "ddpg")
    return std::make_unique<DdpgLowLevel>(obs_dim, goal_dim, act_dim, action_max, config, init_rng);
  return std::make_unique<SacLowLevel>(obs_dim, goal_dim, act_dim, action_max, config, init_rng);
}

// ---- DDPG (the reference) --------------------------------------------------------------------

DdpgLowLevel::DdpgLowLevel(int obs_dim, int goal_dim, int act_dim, double action_max,
                           const LowSection& config, Rng& init_rng)
    : LowLevel(obs_dim, goal_dim, act_dim, action_max, config),
      ddpg_(obs_dim, goal_dim, act_dim, action_max, config.ddpg, init_rng) {}

void DdpgLowLevel::act(std::span<const float> obs, std::span<const float> goal, bool explore,
                       Rng& rng, std::span<float> action) {
  ddpg_.act(obs, goal, action);
  if (!explore) return;
  // a = clip(mu + noise_eps * a_max * N(0, I)), then with prob. random_eps a uniform action.
  for (int i = 0; i < act_dim_; ++i)
    action[i] = static_cast<float>(std::clamp(action[i] + config_.noise_eps * action_max_ * rng.normal(),
                                              -action_max_, action_max_));
  if (rng.uniform() < config_.random_eps)
    for (int i = 0; i < act_dim_; ++i)
      action[i] = static_cast<float>(rng.uniform(-action_max_, action_max_));
}

rl::LowLosses DdpgLowLevel::learn(int index, Rng&) {
  const bool soft_update = index % config_.target_update_period == 0;
  const int b = config_.batch;
  if (raw_)
    return ddpg_.update_raw({sampled_.obs.data(), sampled_.goal.data(), sampled_.action.data(),
                             reward_.data(), sampled_.next_obs.data(), not_done_.data(), b},
                            worker_, soft_update);
  auto t = [b](std::vector<float>& v, int64_t width) {
    return torch::from_blob(v.data(), {b, width}, torch::kFloat32);
  };
  const rl::LowLosses l = ddpg_.update({t(sampled_.obs, obs_dim_), t(sampled_.goal, goal_dim_),
                                        t(sampled_.action, act_dim_), t(reward_, 1),
                                        t(sampled_.next_obs, obs_dim_), t(not_done_, 1)});
  if (soft_update) ddpg_.soft_update_targets();
  return l;
}

void DdpgLowLevel::start_episode(long episode) {
  const int every = config_.lr_decay_every;
  if (every > 0 && episode > 0 && episode % every == 0)
    ddpg_.set_lr(decayed_lr(config_.ddpg.lr_actor, episode, every),
                 decayed_lr(config_.ddpg.lr_critic, episode, every));
}

void DdpgLowLevel::state(rl::StateIo& io) {
  io.params("actor", ddpg_.actor_params());
  io.params("critic", ddpg_.critic_params());
  io.target("actor_target", ddpg_.actor_target_params(), ddpg_.actor_params());
  io.target("critic_target", ddpg_.critic_target_params(), ddpg_.critic_params());
  io.adam("actor_adam", ddpg_.actor_optimizer());
  io.adam("critic_adam", ddpg_.critic_optimizer());
}

void DdpgLowLevel::load_transfer(rl::StateIo& io, bool with_critic) {
  io.params("actor", ddpg_.actor_params());
  ddpg_.actor_target_params().copy_from(ddpg_.actor_params());
  if (!with_critic) return;
  io.params("critic", ddpg_.critic_params());
  ddpg_.critic_target_params().copy_from(ddpg_.critic_params());
}

int64_t DdpgLowLevel::macs_per_update() const { return config_.batch * ddpg_.macs_per_update_row(); }

void DdpgLowLevel::use_raw(bool on, concurrency::Worker* worker) {
  raw_ = on;
  worker_ = worker;
  ddpg_.use_raw(on);
}

// ---- SAC (the paper's Appendix B) ------------------------------------------------------------

SacLowLevel::SacLowLevel(int obs_dim, int goal_dim, int act_dim, double action_max,
                         const LowSection& config, Rng& init_rng)
    : LowLevel(obs_dim, goal_dim, act_dim, action_max, config),
      sac_(obs_dim + goal_dim, act_dim, config.sac_unit_actions ? 1.0 : action_max, config.sac, init_rng),
      to_env_(config.sac_unit_actions ? action_max : 1.0),
      input_(obs_dim + goal_dim) {}

void SacLowLevel::act(std::span<const float> obs, std::span<const float> goal, bool explore,
                      Rng& rng, std::span<float> action) {
  std::copy(obs.begin(), obs.end(), input_.begin());
  std::copy(goal.begin(), goal.end(), input_.begin() + obs_dim_);
  sac_.act(input_, action, /*deterministic=*/!explore, rng);
  if (to_env_ != 1) rl::scale_actions(action, action, to_env_);
}

float* SacLowLevel::learner_actions() {
  if (to_env_ == 1) return sampled_.action.data();
  unit_action_.resize(sampled_.action.size());
  rl::scale_actions(sampled_.action, unit_action_, 1 / to_env_);
  return unit_action_.data();
}

rl::LowLosses SacLowLevel::learn(int, Rng& sac_rng) {
  const int b = config_.batch;
  if (raw_) {
    // [s, g] and [s', g] rows for the SAC's input.
    rl::concat_rows(obs_goal_, b, sampled_.obs.data(), obs_dim_, sampled_.goal.data(), goal_dim_);
    rl::concat_rows(next_obs_goal_, b, sampled_.next_obs.data(), obs_dim_, sampled_.goal.data(),
                    goal_dim_);
    const rl::SacLosses l =
        sac_.update_raw({obs_goal_.data(), learner_actions(), reward_.data(),
                         next_obs_goal_.data(), not_done_.data(), b},
                        sac_rng, worker_);
    return {l.policy, l.critic, l.q_mean};
  }
  auto t = [b](std::vector<float>& v, int64_t width) {
    return torch::from_blob(v.data(), {b, width}, torch::kFloat32);
  };
  const torch::Tensor goal = t(sampled_.goal, goal_dim_);
  const torch::Tensor action = torch::from_blob(learner_actions(), {b, act_dim_}, torch::kFloat32);
  const rl::SacLosses l = sac_.update(
      {torch::cat({t(sampled_.obs, obs_dim_), goal}, 1), action, t(reward_, 1),
       torch::cat({t(sampled_.next_obs, obs_dim_), goal}, 1), t(not_done_, 1)},
      sac_rng);
  return {l.policy, l.critic, l.q_mean};
}

void SacLowLevel::state(rl::StateIo& io) {
  io.params("policy", sac_.policy_params());
  io.params("critic", sac_.critic_params());
  io.target("critic_target", sac_.target_params(), sac_.critic_params());
  io.adam("policy_adam", sac_.policy_optimizer());
  io.adam("critic_adam", sac_.critic_optimizer());
}

void SacLowLevel::load_transfer(rl::StateIo& io, bool with_critic) {
  io.params("policy", sac_.policy_params());
  if (!with_critic) return;
  io.params("critic", sac_.critic_params());
  sac_.target_params().copy_from(sac_.critic_params());
}

int64_t SacLowLevel::macs_per_update() const { return config_.batch * sac_.macs_per_update_row(); }

void SacLowLevel::use_raw(bool on, concurrency::Worker* worker) {
  raw_ = on;
  worker_ = worker;
  sac_.use_raw(on);
}

}  // namespace lesson::hrl
