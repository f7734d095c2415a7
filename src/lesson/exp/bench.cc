#include "lesson/exp/bench.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "lesson/concurrency/machine.h"
#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/random_actions.h"
#include "lesson/envs/registry.h"
#include "lesson/exp/methods.h"
#include "lesson/rl/fast/raw_mlp.h"

namespace lesson::exp {
namespace {

using BenchClock = std::chrono::steady_clock;

// How fast this machine is right now, to read the loop's numbers against: one core's sgemm
// rate at the critic's hidden shape (128x400x400), the median of short rounds before and
// after the timed episodes. On a shared VM it moves with the neighbours' load, and every other
// number moves with it.
double sgemm_gflop_per_s(std::vector<double>& rounds) {
  const int n = 128, d = 400;
  std::vector<float> a(static_cast<size_t>(n) * d, 0.5f), w(static_cast<size_t>(d) * d, 0.01f),
      c(static_cast<size_t>(n) * d);
  for (int round = 0; round < 5; ++round) {
    const auto t0 = BenchClock::now();
    for (int i = 0; i < 40; ++i) rl::raw_sgemm('N', 'T', n, d, d, a.data(), d, w.data(), d, 0.f, c.data(), d);
    const double s = std::chrono::duration<double>(BenchClock::now() - t0).count();
    rounds.push_back(40 * 2.0 * n * d * d / s / 1e9);
  }
  std::vector<double> sorted = rounds;
  std::sort(sorted.begin(), sorted.end());
  return sorted[sorted.size() / 2];  // the median of the rounds so far
}

}  // namespace

nlohmann::json bench_train(const PresetRequest& request, int episodes) {
  // Steady state: the high-level (or flat) policy acts, phi learns from the first timed step.
  PresetRequest r = request;
  r.sets = {"high.random_episodes=0", "phi.start_episode=0", "flat.random_steps=0"};
  r.sets.insert(r.sets.end(), request.sets.begin(), request.sets.end());
  const hrl::TrainConfig config = resolve_config(r);
  configure_threads(config.run.threads);
  std::unique_ptr<hrl::Agent> agent = make_agent(config);
  const int T = agent->train_env().spec().max_episode_steps;
  for (int i = 0; i < agent->warmup_episodes(); ++i) agent->train_episode(/*collect_only=*/true);
  agent->timers() = {};
  std::vector<double> sgemm_rounds;
  sgemm_gflop_per_s(sgemm_rounds);
  std::vector<double> seconds;
  for (int i = 0; i < episodes; ++i) {
    const auto t0 = BenchClock::now();
    agent->train_episode();
    seconds.push_back(std::chrono::duration<double>(BenchClock::now() - t0).count());
  }
  const double machine_sgemm = sgemm_gflop_per_s(sgemm_rounds);
  std::sort(seconds.begin(), seconds.end());
  const double median = seconds[seconds.size() / 2];
  const hrl::LoopTimers& t = agent->timers();
  auto per = [](double total, long n) { return n > 0 ? 1e3 * total / n : 0.0; };
  const double update_seconds = t.low_update + t.phi_update + t.high_update;
  const double flops = agent->update_flops();
  return {{"preset", request.preset},
          {"method", agent->method()},
          {"variant", request.variant},
          {"episodes", episodes},
          {"episode_steps", T},
          {"raw_passes", config.run.raw_passes},
          {"learner_threads", config.run.learner_threads},
          {"learner_threads_used", concurrency::resolve_learner_threads(config.run.learner_threads).threads},
          {"env_steps_per_s", T / median},
          {"ms_per_episode", 1e3 * median},
          {"ms_low_update", per(t.low_update, t.low_updates)},
          {"ms_phi_update", per(t.phi_update, t.phi_updates)},
          {"ms_high_update", per(t.high_update, t.high_updates)},
          {"us_act_per_step", 1e3 * per(t.act + t.phi_encode, t.steps)},
          {"us_env_per_step", 1e3 * per(t.env, t.steps)},
          {"us_loop_per_step", 1e3 * per(t.stepping, t.steps)},
          {"low_updates_per_episode", t.low_updates / episodes},
          {"phi_updates_per_episode", t.phi_updates / episodes},
          {"high_updates_per_episode", t.high_updates / episodes},
          {"gflop_per_s", update_seconds > 0 ? flops / update_seconds / 1e9 : 0.0},
          {"machine_sgemm_gflop_per_s", machine_sgemm}};
}

EnvThroughput env_throughput(const std::string& name, long steps, int rounds) {
  auto env_ptr = envs::make_env(name);
  auto& env = dynamic_cast<envs::maze::MazeEnv&>(*env_ptr);
  envs::RandomActions actions(env.spec().action, 1);
  const mjModel* m = env.model();
  const std::unique_ptr<mjData, void (*)(mjData*)> owned(mj_makeData(m), mj_deleteData);
  mjData* bare = owned.get();
  const int frame_skip = env.robot().frame_skip();
  Rng ctrl_rng(2);
  double best_env = 0, best_bare = 0;
  env.reset(0);
  for (long t = 0; t < 200; ++t) env.step(actions.next());  // warm-up
  mj_forward(m, bare);
  for (int r = 0; r < rounds; ++r) {
    env.reset();
    auto t0 = BenchClock::now();
    for (long t = 0; t < steps; ++t)
      if (env.step(actions.next()).truncated) env.reset();
    best_env = std::max(best_env, steps / std::chrono::duration<double>(BenchClock::now() - t0).count());

    mj_resetData(m, bare);
    t0 = BenchClock::now();
    for (long t = 0; t < steps; ++t) {
      for (int i = 0; i < m->nu; ++i)
        bare->ctrl[i] = ctrl_rng.uniform(m->actuator_ctrlrange[2 * i], m->actuator_ctrlrange[2 * i + 1]);
      for (int k = 0; k < frame_skip; ++k) mj_step(m, bare);
      if ((t + 1) % env.spec().max_episode_steps == 0) mj_resetData(m, bare);
    }
    best_bare = std::max(best_bare, steps / std::chrono::duration<double>(BenchClock::now() - t0).count());
  }
  return {name, best_env, best_bare};
}

}  // namespace lesson::exp
