// Google Benchmark: one update of each learner at the reference shapes (Ant Maze), one thread.
#include <benchmark/benchmark.h>

#include "lesson/exp/run.h"
#include "lesson/rl/ddpg.h"
#include "lesson/rl/sac.h"
#include "lesson/rl/tensor_util.h"
#include "lesson/subgoal/slowness.h"

namespace {

using namespace lesson;

void BM_DdpgUpdate(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Ddpg ddpg(29, 2, 8, 16.0, {}, rng);
  ddpg.use_onednn(state.range(0) != 0);
  const int64_t b = 128;
  rl::LowBatch batch{torch::randn({b, 29}), torch::randn({b, 2}), torch::randn({b, 8}),
                     -torch::rand({b, 1}), torch::randn({b, 29}), torch::ones({b, 1})};
  for (auto _ : state) ddpg.update(batch);
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * ddpg.macs_per_update_row() * b,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DdpgUpdate)->Arg(0)->Arg(1)->ArgName("onednn")->Unit(benchmark::kMillisecond);

void BM_SacUpdate(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Sac sac(31, 2, 10.0, {}, rng);
  sac.use_onednn(state.range(0) != 0);
  const int64_t b = 128;
  rl::SacBatch batch{torch::randn({b, 31}), torch::randn({b, 2}), -torch::rand({b, 1}),
                     torch::randn({b, 31}), torch::ones({b, 1})};
  for (auto _ : state) sac.update(batch, rng);
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * sac.macs_per_update_row() * b,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SacUpdate)->Arg(0)->Arg(1)->ArgName("onednn")->Unit(benchmark::kMillisecond);

void BM_DdpgAct(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Ddpg ddpg(29, 2, 8, 16.0, {}, rng);
  std::vector<float> obs(29, 0.1f), goal(2, 0.5f), action(8);
  for (auto _ : state) ddpg.act(obs, goal, action);
}
BENCHMARK(BM_DdpgAct)->Unit(benchmark::kMicrosecond);

void BM_PhiEncode(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  subgoal::Slowness phi(29, {}, rng);
  std::vector<float> obs(29, 0.1f), out(2);
  for (auto _ : state) phi.encode_one(obs, out);
}
BENCHMARK(BM_PhiEncode)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
