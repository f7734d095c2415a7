// The agent tests' main: one math thread, as `lesson train` runs (exp::configure_threads).
// Tests that build agents directly would otherwise run LibTorch on OpenMP's default pool, whose
// threads spin while they wait: on a loaded 2-core machine a 5 s test then took over 600 s.
#include <gtest/gtest.h>

#include "lesson/exp/run.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  lesson::exp::configure_threads(1);
  return RUN_ALL_TESTS();
}
