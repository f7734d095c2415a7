// How the steps of one high-level interval are spread over the two threads. The trainer's
// episode (trainer.cc) defines each step as four parts; a schedule only orders them:
//   act(t)      the low-level action for s_t (the low actor, the subgoal, the explore stream)
//   env(t)      the env step and the step's rows of the episode (the env's own stream)
//   learn(t, w) the learner work due at step t (replay and SAC streams; w: a thread it may use)
//   consume(t)  phi(s_{t+1}) with phi as it is, and the step's statistics
// act/env read nothing learn writes, and every stream is drawn in the same order whatever the
// schedule: the serial, in-step and pipelined schedules give the same run bit for bit (the
// trainer tests compare them).
#pragma once

#include "lesson/concurrency/worker.h"

namespace lesson::hrl {

class StepParts {
 public:
  virtual ~StepParts() = default;
  virtual void act(int t) = 0;
  virtual void env(int t) = 0;
  virtual void learn(int t, concurrency::Worker* worker) = 0;
  virtual void consume(int t) = 0;
};

// Steps t0 .. t1-1 in order, each as act, learn beside env (on the worker when there is one),
// consume. Needed where the next action depends on this step's learning (per-step low-level
// updates).
void run_in_step(StepParts& step, int t0, int t1, concurrency::Worker* worker);

// The worker runs the interval's act + env parts one after the other (nothing in them waits
// for learning), while this thread runs each step's learn part and consumes the step once the
// worker has published it.
void run_pipelined(StepParts& step, int t0, int t1, concurrency::Worker& worker,
                   concurrency::Progress& progress);

}  // namespace lesson::hrl
