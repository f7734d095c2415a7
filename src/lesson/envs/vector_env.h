// N copies of one environment stepped together, their results in contiguous arrays that the
// caller reads in place (row i is env i): the Python bindings' vector env, which hands these
// arrays to numpy without a copy or a per-step Python object.
//
// Ended episodes reset at once (autoreset): after a step where env i terminated (success, where
// success ends the episode) or was truncated (time limit), row i holds the first observation of
// its next episode and final_* row i the last one of the episode that ended.
//
// The envs are split over `threads` threads: the caller's own and threads - 1 workers
// (concurrency/worker.h). Each env owns its RNG and buffers, so the results are the same for
// every split and equal those of N single envs stepped in turn.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "lesson/concurrency/worker.h"
#include "lesson/envs/registry.h"

namespace lesson::envs {

class VectorEnv {
 public:
  // Throws std::invalid_argument for n < 1 or threads < 1 (and make_env's errors).
  VectorEnv(const std::string& name, const EnvOptions& options, int n, int threads = 1);
  ~VectorEnv();

  int size() const { return static_cast<int>(envs_.size()); }
  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  const EnvSpec& spec() const { return envs_.front()->spec(); }
  GoalEnv& env(int i) { return *envs_.at(i); }

  // Resets every env; with a seed, env i is reseeded with seed + i first.
  void reset(std::optional<uint64_t> seed = std::nullopt);
  // One step of every env: actions holds size() rows of spec().action.dim() floats.
  void step(const float* actions);

  // Rows of observation.dim(), achieved_goal.dim() and desired_goal.dim() floats.
  std::vector<float> observation, achieved_goal, desired_goal;
  // The last state of an episode that ended on the latest step (rows where done).
  std::vector<float> final_observation, final_achieved_goal;
  std::vector<double> reward;
  std::vector<uint8_t> terminated, truncated, success;

 private:
  void step_part(int part);  // part p of threads() contiguous shares
  void step_range(int begin, int end, const float* actions);
  void copy_obs(int i, const Obs& obs);

  std::vector<std::unique_ptr<GoalEnv>> envs_;
  std::vector<std::unique_ptr<concurrency::Worker>> workers_;
  size_t obs_dim_, ag_dim_, dg_dim_, act_dim_;
  const float* actions_ = nullptr;  // the current step's, for the workers' shares
};

}  // namespace lesson::envs
