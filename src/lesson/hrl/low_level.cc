#include "lesson/hrl/low_level.h"

#include <algorithm>
#include <cmath>

#include "lesson/io/archive.h"
#include "lesson/rl/serialize.h"
#include "lesson/rl/tensor_util.h"
#include "lesson/util/distance.h"

namespace lesson::hrl {

LowLevel::LowLevel(int obs_dim, int goal_dim, int act_dim, double action_max,
                   const LowSection& config, Rng& init_rng)
    : config_(config),
      obs_dim_(obs_dim),
      goal_dim_(goal_dim),
      act_dim_(act_dim),
      action_max_(action_max) {
  if (config.algo == "ddpg")
    ddpg_ = std::make_unique<rl::Ddpg>(obs_dim, goal_dim, act_dim, action_max, config.ddpg, init_rng);
  else
    sac_ = std::make_unique<rl::Sac>(obs_dim + goal_dim, act_dim, action_max, config.sac, init_rng);
  input_.resize(obs_dim + goal_dim);
}

void LowLevel::act(std::span<const float> obs, std::span<const float> goal, bool explore, Rng& rng,
                   std::span<float> action) {
  if (sac_) {
    std::copy(obs.begin(), obs.end(), input_.begin());
    std::copy(goal.begin(), goal.end(), input_.begin() + obs_dim_);
    sac_->act(input_, action, /*deterministic=*/!explore, rng);
    return;
  }
  ddpg_->act(obs, goal, action);
  if (!explore) return;
  // a = clip(mu + noise_eps * a_max * N(0, I)), then with prob. random_eps a uniform action.
  for (int i = 0; i < act_dim_; ++i)
    action[i] = static_cast<float>(std::clamp(action[i] + config_.noise_eps * action_max_ * rng.normal(),
                                              -action_max_, action_max_));
  if (rng.uniform() < config_.random_eps)
    for (int i = 0; i < act_dim_; ++i)
      action[i] = static_cast<float>(rng.uniform(-action_max_, action_max_));
}

LowReward low_reward(std::span<const float> next_ag, std::span<const float> goal, double coeff,
                     double done_distance) {
  const double dist = l2_distance(next_ag, goal);
  return {static_cast<float>(-coeff * dist), dist > done_distance ? 1.f : 0.f};
}

void LowLevel::build_batch(const rl::EpisodeReplay& replay, Rng& rng) {
  const int b = config_.batch;
  replay.sample_transitions(b, rng, sampled_);
  reward_.resize(b);
  not_done_.resize(b);
  const size_t k = goal_dim_;
  for (int i = 0; i < b; ++i) {
    const LowReward r = low_reward({sampled_.next_ag.data() + i * k, k},
                                   {sampled_.goal.data() + i * k, k}, config_.reward_coeff,
                                   config_.done_distance);
    reward_[i] = r.reward;
    not_done_[i] = r.not_done;
  }
}

rl::LowLosses LowLevel::update(const rl::EpisodeReplay& replay, int index, Rng& replay_rng,
                               Rng& sac_rng) {
  build_batch(replay, replay_rng);
  const int64_t b = config_.batch;
  auto t = [b](std::vector<float>& v, int64_t width) {
    return torch::from_blob(v.data(), {b, width}, torch::kFloat32);
  };
  if (ddpg_ && raw_) {
    const rl::LowLosses l = ddpg_->update_raw(
        {sampled_.obs.data(), sampled_.goal.data(), sampled_.action.data(), reward_.data(),
         sampled_.next_obs.data(), not_done_.data(), static_cast<int>(b)},
        worker_, /*soft_update=*/index % config_.target_update_period == 0);
    return l;
  }
  if (ddpg_) {
    rl::LowBatch batch{t(sampled_.obs, obs_dim_),    t(sampled_.goal, goal_dim_),
                       t(sampled_.action, act_dim_), t(reward_, 1),
                       t(sampled_.next_obs, obs_dim_), t(not_done_, 1)};
    const rl::LowLosses l = ddpg_->update(batch);
    if (index % config_.target_update_period == 0) ddpg_->soft_update_targets();
    return l;
  }
  if (raw_) {
    // [s, g] and [s', g] rows for the SAC's input.
    rl::concat_rows(obs_goal_, b, sampled_.obs.data(), obs_dim_, sampled_.goal.data(), goal_dim_);
    rl::concat_rows(next_obs_goal_, b, sampled_.next_obs.data(), obs_dim_, sampled_.goal.data(),
                    goal_dim_);
    const rl::SacLosses l =
        sac_->update_raw({obs_goal_.data(), sampled_.action.data(), reward_.data(),
                          next_obs_goal_.data(), not_done_.data(), static_cast<int>(b)},
                         sac_rng, worker_);
    return {l.policy, l.critic, l.q_mean};
  }
  const torch::Tensor goal = t(sampled_.goal, goal_dim_);
  rl::SacBatch batch{torch::cat({t(sampled_.obs, obs_dim_), goal}, 1), t(sampled_.action, act_dim_),
                     t(reward_, 1), torch::cat({t(sampled_.next_obs, obs_dim_), goal}, 1),
                     t(not_done_, 1)};
  const rl::SacLosses l = sac_->update(batch, sac_rng);
  return {l.policy, l.critic, l.q_mean};
}

double decayed_lr(double base, long episode, int every) {
  if (every <= 0 || episode <= 0) return base;
  return base * std::pow(0.5, static_cast<double>(episode / every));
}

void LowLevel::start_episode(long episode) {
  const int every = config_.lr_decay_every;
  if (!ddpg_ || every <= 0) return;
  if (episode > 0 && episode % every == 0)
    ddpg_->set_lr(decayed_lr(config_.ddpg.lr_actor, episode, every),
                  decayed_lr(config_.ddpg.lr_critic, episode, every));
}

void LowLevel::save(io::Archive& ar, const std::string& p) {
  if (ddpg_) {
    rl::save_params(ar, p + "actor", ddpg_->actor_params());
    rl::save_params(ar, p + "critic", ddpg_->critic_params());
    rl::save_params(ar, p + "actor_target", ddpg_->actor_target_params());
    rl::save_params(ar, p + "critic_target", ddpg_->critic_target_params());
    rl::save_adam(ar, p + "actor_adam", ddpg_->actor_optimizer());
    rl::save_adam(ar, p + "critic_adam", ddpg_->critic_optimizer());
  } else {
    rl::save_params(ar, p + "policy", sac_->policy_params());
    rl::save_params(ar, p + "critic", sac_->critic_params());
    rl::save_params(ar, p + "critic_target", sac_->target_params());
    rl::save_adam(ar, p + "policy_adam", sac_->policy_optimizer());
    rl::save_adam(ar, p + "critic_adam", sac_->critic_optimizer());
  }
}

void LowLevel::load(const io::Archive& ar, const std::string& p) {
  if (ddpg_) {
    rl::load_params(ar, p + "actor", ddpg_->actor_params());
    rl::load_params(ar, p + "critic", ddpg_->critic_params());
    rl::load_params(ar, p + "actor_target", ddpg_->actor_target_params());
    rl::load_params(ar, p + "critic_target", ddpg_->critic_target_params());
    rl::load_adam(ar, p + "actor_adam", ddpg_->actor_optimizer());
    rl::load_adam(ar, p + "critic_adam", ddpg_->critic_optimizer());
  } else {
    rl::load_params(ar, p + "policy", sac_->policy_params());
    rl::load_params(ar, p + "critic", sac_->critic_params());
    rl::load_params(ar, p + "critic_target", sac_->target_params());
    rl::load_adam(ar, p + "policy_adam", sac_->policy_optimizer());
    rl::load_adam(ar, p + "critic_adam", sac_->critic_optimizer());
  }
}

void LowLevel::load_transfer(const io::Archive& ar, const std::string& p, bool with_critic) {
  if (ddpg_) {
    rl::load_params(ar, p + "actor", ddpg_->actor_params());
    ddpg_->actor_target_params().copy_from(ddpg_->actor_params());
    if (with_critic) {
      rl::load_params(ar, p + "critic", ddpg_->critic_params());
      ddpg_->critic_target_params().copy_from(ddpg_->critic_params());
    }
  } else {
    rl::load_params(ar, p + "policy", sac_->policy_params());
    if (with_critic) {
      rl::load_params(ar, p + "critic", sac_->critic_params());
      sac_->target_params().copy_from(sac_->critic_params());
    }
  }
}

int64_t LowLevel::macs_per_update() const {
  return config_.batch * (ddpg_ ? ddpg_->macs_per_update_row() : sac_->macs_per_update_row());
}

}  // namespace lesson::hrl
