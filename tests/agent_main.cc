// The agent tests' main: one math thread, as `lesson train` runs (exp::configure_threads).
// Tests that build agents directly would otherwise run LibTorch on OpenMP's default pool, whose
// threads spin while they wait: on a loaded 2-core machine a 5 s test then took over 600 s.
//
// LibTorch seeds its default generator from the OS at start-up, so a test drawing its inputs
// with torch::randn saw new inputs on every run: one in 40 runs of the squashed-Gaussian test
// failed so (CI, 2026-12-23). Each test starts with the generator at the same seed, whether it
// runs alone (ctest) or after others (the whole binary, a --gtest_filter, --gtest_repeat).
#include <ATen/Context.h>
#include <gtest/gtest.h>

#include "lesson/exp/run.h"

namespace {
class SeedTorchPerTest : public ::testing::EmptyTestEventListener {
  void OnTestStart(const ::testing::TestInfo&) override { at::manual_seed(20261223); }
};
}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  lesson::exp::configure_threads(1);
  ::testing::UnitTest::GetInstance()->listeners().Append(new SeedTorchPerTest);
  return RUN_ALL_TESTS();
}
