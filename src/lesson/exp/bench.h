// The throughput measurements behind `lesson bench`: the steady-state training loop of a preset
// timed per component (`bench train`), and each MuJoCo env's steps/s beside bare mj_step on the
// same model (`bench env`). The CLI only prints them.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "lesson/exp/run.h"

namespace lesson::exp {

// Trains the preset's method past its warm-up (collection only), then `episodes` timed episodes;
// the result names each number (env_steps_per_s from the median episode, ms per update of each
// part, us per step of acting, env and loop, GFLOP/s of the updates, and this machine's one-core
// sgemm rate at the critic's shape before and after, to read the rest against).
nlohmann::json bench_train(const PresetRequest& request, int episodes);

// Env steps/s with random actions and bare mj_step steps/s on the same model (frame_skip
// included), in alternating rounds; the best round of each counts.
struct EnvThroughput {
  std::string env;
  double env_steps_per_s = 0, bare_steps_per_s = 0;
};
EnvThroughput env_throughput(const std::string& env, long steps, int rounds);

}  // namespace lesson::exp
