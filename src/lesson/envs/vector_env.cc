#include "lesson/envs/vector_env.h"

#include <fmt/format.h>

#include <algorithm>
#include <span>
#include <stdexcept>

namespace lesson::envs {

VectorEnv::VectorEnv(const std::string& name, const EnvOptions& options, int n, int threads) {
  if (n < 1) throw std::invalid_argument(fmt::format("vector env: n = {} must be at least 1", n));
  if (threads < 1)
    throw std::invalid_argument(fmt::format("vector env: threads = {} must be at least 1", threads));
  for (int i = 0; i < n; ++i) envs_.push_back(make_env(name, options));
  const EnvSpec& s = spec();
  obs_dim_ = s.observation.dim();
  ag_dim_ = s.achieved_goal.dim();
  dg_dim_ = s.desired_goal.dim();
  act_dim_ = s.action.dim();
  observation.assign(n * obs_dim_, 0.f);
  achieved_goal.assign(n * ag_dim_, 0.f);
  desired_goal.assign(n * dg_dim_, 0.f);
  final_observation.assign(n * obs_dim_, 0.f);
  final_achieved_goal.assign(n * ag_dim_, 0.f);
  reward.assign(n, 0.0);
  terminated.assign(n, 0);
  truncated.assign(n, 0);
  success.assign(n, 0);
  for (int t = 1; t < std::min(threads, n); ++t)
    workers_.push_back(std::make_unique<concurrency::Worker>());
}

VectorEnv::~VectorEnv() = default;

void VectorEnv::copy_obs(int i, const Obs& obs) {
  std::copy(obs.observation.begin(), obs.observation.end(), observation.begin() + i * obs_dim_);
  std::copy(obs.achieved_goal.begin(), obs.achieved_goal.end(), achieved_goal.begin() + i * ag_dim_);
  std::copy(obs.desired_goal.begin(), obs.desired_goal.end(), desired_goal.begin() + i * dg_dim_);
}

void VectorEnv::reset(std::optional<uint64_t> seed) {
  for (int i = 0; i < size(); ++i) {
    copy_obs(i, envs_[i]->reset(seed ? std::optional<uint64_t>(*seed + i) : std::nullopt));
    reward[i] = 0.0;
    terminated[i] = truncated[i] = success[i] = 0;
  }
}

void VectorEnv::step_range(int begin, int end, const float* actions) {
  for (int i = begin; i < end; ++i) {
    GoalEnv& env = *envs_[i];
    const Step s = env.step(std::span<const float>(actions + i * act_dim_, act_dim_));
    reward[i] = s.reward;
    success[i] = s.success;
    terminated[i] = s.success && env.spec().success_ends_episode;
    truncated[i] = s.truncated;
    if (terminated[i] || truncated[i]) {
      std::copy(s.obs->observation.begin(), s.obs->observation.end(),
                final_observation.begin() + i * obs_dim_);
      std::copy(s.obs->achieved_goal.begin(), s.obs->achieved_goal.end(),
                final_achieved_goal.begin() + i * ag_dim_);
      copy_obs(i, env.reset());
    } else {
      copy_obs(i, *s.obs);
    }
  }
}

void VectorEnv::step(const float* actions) {
  // Contiguous shares: the caller takes the first, each worker one of the rest. The jobs
  // capture only (this, part), small enough for std::function to hold without allocating.
  actions_ = actions;
  for (int p = 1; p < threads(); ++p) workers_[p - 1]->submit([this, p] { step_part(p); });
  std::exception_ptr error;
  try {
    step_part(0);
  } catch (...) {
    error = std::current_exception();
  }
  for (auto& w : workers_) {
    try {
      w->wait();
    } catch (...) {
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
}

void VectorEnv::step_part(int part) {
  const int64_t n = size(), parts = threads();
  step_range(static_cast<int>(n * part / parts), static_cast<int>(n * (part + 1) / parts), actions_);
}

}  // namespace lesson::envs
