// `lesson bench train`: the steady-state training loop, timed per component (exp/bench.h).
#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "lesson/exp/bench.h"
#include "lesson/exp/run.h"
#include "lesson/exp/methods.h"

namespace lesson::cli {

void add_bench_train_command(CLI::App* bench) {
  auto* cmd = bench->add_subcommand("train", "time the steady-state training loop of a preset");
  static exp::PresetRequest req;
  static int episodes = 3;
  static bool json = false;
  cmd->add_option("--preset", req.preset, "task preset")->required();
  cmd->add_option("--variant", req.variant, "reference or paper")
      ->check(CLI::IsMember({"reference", "paper"}));
  cmd->add_option("--method", req.method, "method: a subgoal space or a baseline")->check(CLI::IsMember(exp::method_names()));
  cmd->add_option("--episodes", episodes, "timed episodes (the median counts)")->check(CLI::PositiveNumber);
  cmd->add_option("--set", req.sets, "overrides");
  cmd->add_flag("--json", json, "print JSON");
  cmd->callback([] {
    const nlohmann::json j = exp::bench_train(req, episodes);
    if (json) {
      fmt::print("{}\n", j.dump(2));
      return;
    }
    fmt::print("{} ({}, {}): {:.0f} env steps/s, {:.0f} ms per {}-step episode (median of {})\n",
               req.preset, j["method"].get<std::string>(), req.variant, j["env_steps_per_s"].get<double>(),
               j["ms_per_episode"].get<double>(), j["episode_steps"].get<int>(), episodes);
    fmt::print("  low update   {:8.3f} ms  x {}\n", j["ms_low_update"].get<double>(), j["low_updates_per_episode"].get<long>());
    fmt::print("  phi update   {:8.3f} ms  x {}\n", j["ms_phi_update"].get<double>(), j["phi_updates_per_episode"].get<long>());
    fmt::print("  high update  {:8.3f} ms  x {}\n", j["ms_high_update"].get<double>(), j["high_updates_per_episode"].get<long>());
    fmt::print("  acting       {:8.1f} us per step (both levels and phi)\n", j["us_act_per_step"].get<double>());
    fmt::print("  environment  {:8.1f} us per step\n", j["us_env_per_step"].get<double>());
    fmt::print("  step loop    {:8.1f} us per step (all but the end-of-episode updates)\n",
               j["us_loop_per_step"].get<double>());
    fmt::print("  updates run at {:.1f} GFLOP/s; this machine's sgemm now {:.1f} GFLOP/s per core\n",
               j["gflop_per_s"].get<double>(), j["machine_sgemm_gflop_per_s"].get<double>());
  });
}

}  // namespace lesson::cli
