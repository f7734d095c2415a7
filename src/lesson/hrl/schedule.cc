#include "lesson/hrl/schedule.h"

namespace lesson::hrl {

void run_in_step(StepParts& step, int t0, int t1, concurrency::Worker* worker) {
  for (int t = t0; t < t1; ++t) {
    step.act(t);
    concurrency::run_pair(worker, [&] { step.learn(t, worker); }, [&] { step.env(t); });
    step.consume(t);
  }
}

void run_pipelined(StepParts& step, int t0, int t1, concurrency::Worker& worker,
                   concurrency::Progress& progress) {
  progress.reset();
  worker.submit([&] {
    try {
      for (int t = t0; t < t1; ++t) {
        step.act(t);
        step.env(t);
        progress.publish(t + 1 - t0);
      }
    } catch (...) {
      progress.abort();
      throw;
    }
  });
  try {
    for (int t = t0; t < t1; ++t) {
      step.learn(t, nullptr);  // the worker is busy with the env parts
      if (!progress.wait_for(t + 1 - t0)) break;  // the env part threw: rethrown below
      step.consume(t);
    }
  } catch (...) {
    try {
      worker.wait();  // its job reads the caller's frame: let it finish before unwinding
    } catch (...) {
    }
    throw;
  }
  worker.wait();
}

}  // namespace lesson::hrl
