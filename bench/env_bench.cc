// Google Benchmark: env step vs bare physics for each MuJoCo environment.
// (`lesson bench env` reports the same comparison as a table or JSON.)
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/registry.h"

namespace {

using lesson::Rng;

void BM_EnvStep(benchmark::State& state, std::string name) {
  auto env = lesson::envs::make_env(name);
  const auto& box = env->spec().action;
  Rng rng(1);
  std::vector<float> a(box.dim());
  env->reset(0);
  for (auto _ : state) {
    for (size_t i = 0; i < a.size(); ++i) a[i] = static_cast<float>(rng.uniform(box.low[i], box.high[i]));
    if (env->step(a).truncated) env->reset();
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_BarePhysics(benchmark::State& state, std::string name) {
  auto env_ptr = lesson::envs::make_env(name);
  auto& env = dynamic_cast<lesson::envs::maze::MazeEnv&>(*env_ptr);
  const mjModel* m = env.model();
  mjData* d = mj_makeData(m);
  const int frame_skip = env.robot().frame_skip();
  Rng rng(2);
  long t = 0;
  for (auto _ : state) {
    for (int i = 0; i < m->nu; ++i)
      d->ctrl[i] = rng.uniform(m->actuator_ctrlrange[2 * i], m->actuator_ctrlrange[2 * i + 1]);
    for (int k = 0; k < frame_skip; ++k) mj_step(m, d);
    if (++t % env.spec().max_episode_steps == 0) mj_resetData(m, d);
  }
  mj_deleteData(d);
  state.SetItemsProcessed(state.iterations());
}

void BM_NChainStep(benchmark::State& state) {
  auto env = lesson::envs::make_env("nchain");
  const std::vector<float> a{1.f};
  env->reset(0);
  for (auto _ : state)
    if (env->step(a).truncated) env->reset();
  state.SetItemsProcessed(state.iterations());
}

}  // namespace

BENCHMARK_CAPTURE(BM_EnvStep, ant_maze, std::string("ant-maze"));
BENCHMARK_CAPTURE(BM_BarePhysics, ant_maze, std::string("ant-maze"));
BENCHMARK_CAPTURE(BM_EnvStep, ant_push_img, std::string("ant-push-img"));
BENCHMARK_CAPTURE(BM_BarePhysics, ant_push_img, std::string("ant-push-img"));
BENCHMARK_CAPTURE(BM_EnvStep, point_maze, std::string("point-maze"));
BENCHMARK_CAPTURE(BM_BarePhysics, point_maze, std::string("point-maze"));
BENCHMARK(BM_NChainStep);
BENCHMARK_MAIN();
