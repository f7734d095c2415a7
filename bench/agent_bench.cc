// Google Benchmark: one update of each learner at the reference shapes (Ant Maze), one thread.
#include <benchmark/benchmark.h>

#include <chrono>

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

// The hand-written update; Arg = learner threads (2: the critic step on a worker thread).
void BM_DdpgRawUpdate(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Ddpg ddpg(29, 2, 8, 16.0, {}, rng);
  std::unique_ptr<concurrency::Worker> worker;
  if (state.range(0) == 2) worker = std::make_unique<concurrency::Worker>();
  const int64_t b = 128;
  std::vector<torch::Tensor> t{torch::randn({b, 29}), torch::randn({b, 2}), torch::randn({b, 8}),
                               -torch::rand({b, 1}), torch::randn({b, 29}), torch::ones({b, 1})};
  const rl::RawLowBatch batch{t[0].data_ptr<float>(), t[1].data_ptr<float>(),
                              t[2].data_ptr<float>(), t[3].data_ptr<float>(),
                              t[4].data_ptr<float>(), t[5].data_ptr<float>(), static_cast<int>(b)};
  for (auto _ : state) ddpg.update_raw(batch, worker.get());
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * ddpg.macs_per_update_row() * b,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DdpgRawUpdate)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();

// oneDNN's sgemm at the critic's hidden shape, the three GEMMs of a layer (forward NT, input
// gradient NN, weight gradient TN); Arg = 0, 1, 2.
void BM_Sgemm400(benchmark::State& state) {
  exp::configure_threads(1);
  const int64_t n = 128, d = 400;
  std::vector<float> a(n * d, 0.5f), w(d * d, 0.01f), c(std::max(n, d) * d);
  const int kind = static_cast<int>(state.range(0));
  for (auto _ : state) {
    if (kind == 0) rl::raw_sgemm('N', 'T', n, d, d, a.data(), d, w.data(), d, 0.f, c.data(), d);
    if (kind == 1) rl::raw_sgemm('N', 'N', n, d, d, a.data(), d, w.data(), d, 0.f, c.data(), d);
    if (kind == 2) rl::raw_sgemm('T', 'N', d, d, n, a.data(), d, a.data(), d, 1.f, c.data(), d);
  }
  state.counters["GFLOP/s"] =
      benchmark::Counter(2.0 * n * d * d, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Sgemm400)->DenseRange(0, 2)->ArgName("nt_nn_tn")->Unit(benchmark::kMicrosecond);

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

// SAC by hand-written passes (the paper's low level: 2x256, batch 128).
void BM_SacRawUpdate(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Sac sac(31, 8, 16.0, {}, rng);
  const int b = 128;
  std::vector<torch::Tensor> t{torch::randn({b, 31}), torch::randn({b, 8}), -torch::rand({b, 1}),
                               torch::randn({b, 31}), torch::ones({b, 1})};
  const rl::RawSacBatch batch{t[0].data_ptr<float>(), t[1].data_ptr<float>(), t[2].data_ptr<float>(),
                              t[3].data_ptr<float>(), t[4].data_ptr<float>(), b};
  // Arg 0: one thread; 1: with an idle worker; 2: with a worker busy for 0.7 ms first, as in
  // the paper variant's loop, where the env step runs there before the update's share.
  const int mode = static_cast<int>(state.range(0));
  std::unique_ptr<concurrency::Worker> worker;
  if (mode > 0) worker = std::make_unique<concurrency::Worker>();
  for (auto _ : state) {
    if (mode == 2)
      worker->submit([] {
        const auto end = std::chrono::steady_clock::now() + std::chrono::microseconds(700);
        while (std::chrono::steady_clock::now() < end) {
        }
      });
    sac.update_raw(batch, rng, worker.get());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * sac.macs_per_update_row() * b,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SacRawUpdate)->DenseRange(0, 2)->ArgName("worker")->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DdpgAct(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  rl::Ddpg ddpg(29, 2, 8, 16.0, {}, rng);
  ddpg.use_raw(state.range(0) != 0);
  std::vector<float> obs(29, 0.1f), goal(2, 0.5f), action(8);
  for (auto _ : state) ddpg.act(obs, goal, action);
}
BENCHMARK(BM_DdpgAct)->Arg(0)->Arg(1)->ArgName("raw")->Unit(benchmark::kMicrosecond);

void BM_PhiEncode(benchmark::State& state) {
  exp::configure_threads(1);
  Rng rng(1);
  subgoal::Slowness phi(29, {}, rng);
  phi.use_raw(state.range(0) != 0);
  std::vector<float> obs(29, 0.1f), out(2);
  for (auto _ : state) phi.encode_one(obs, out);
}
BENCHMARK(BM_PhiEncode)->Arg(0)->Arg(1)->ArgName("raw")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
