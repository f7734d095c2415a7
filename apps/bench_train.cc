// `lesson bench train`: the steady-state training loop, timed per component.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "lesson/exp/run.h"

namespace lesson::cli {

void add_bench_train_command(CLI::App* bench) {
  auto* cmd = bench->add_subcommand("train", "time the steady-state training loop of a preset");
  static exp::PresetRequest req;
  static int episodes = 3;
  static bool json = false;
  cmd->add_option("--preset", req.preset, "task preset")->required();
  cmd->add_option("--variant", req.variant, "reference or paper")
      ->check(CLI::IsMember({"reference", "paper"}));
  cmd->add_option("--method", req.method, "subgoal space");
  cmd->add_option("--episodes", episodes, "timed episodes (the median counts)")->check(CLI::PositiveNumber);
  cmd->add_option("--set", req.sets, "overrides");
  cmd->add_flag("--json", json, "print JSON");
  cmd->callback([] {
    using Clock = std::chrono::steady_clock;
    // Steady state: the high-level policy acts, phi learns from the first timed step.
    std::vector<std::string> sets{"high.random_episodes=0", "phi.start_episode=0"};
    sets.insert(sets.end(), req.sets.begin(), req.sets.end());
    exp::PresetRequest r = req;
    r.sets = sets;
    hrl::TrainConfig config = exp::resolve_config(r);
    exp::configure_threads(config.run.threads);
    hrl::Trainer trainer(config);
    // Pre-fill: enough episodes for the high-level buffer to exceed its batch.
    const int T = trainer.train_env().spec().max_episode_steps;
    const int per_episode = (T + config.high.c - 1) / config.high.c;
    const int prefill = config.high.batch / per_episode + 2;
    for (int i = 0; i < prefill; ++i) trainer.train_episode(/*collect_only=*/true);
    trainer.timers() = {};
    std::vector<double> seconds;
    for (int i = 0; i < episodes; ++i) {
      const auto t0 = Clock::now();
      trainer.train_episode();
      seconds.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    }
    std::vector<double> sorted = seconds;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted[sorted.size() / 2];
    const auto& t = trainer.timers();
    auto per = [](double total, long n) { return n > 0 ? 1e3 * total / n : 0.0; };
    const double update_seconds = t.low_update + t.phi_update + t.high_update;
    const double flops = 2.0 * (static_cast<double>(trainer.macs_low_update()) * t.low_updates +
                                static_cast<double>(trainer.macs_phi_update()) * t.phi_updates +
                                static_cast<double>(trainer.macs_high_update()) * t.high_updates);
    nlohmann::json j{{"preset", req.preset},
                     {"variant", req.variant},
                     {"episodes", episodes},
                     {"episode_steps", T},
                     {"raw_passes", config.run.raw_passes},
                     {"learner_threads", config.run.learner_threads},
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
                     {"gflop_per_s", update_seconds > 0 ? flops / update_seconds / 1e9 : 0.0}};
    if (json) {
      fmt::print("{}\n", j.dump(2));
      return;
    }
    fmt::print("{} ({}): {:.0f} env steps/s, {:.0f} ms per {}-step episode (median of {})\n",
               req.preset, req.variant, j["env_steps_per_s"].get<double>(),
               j["ms_per_episode"].get<double>(), T, episodes);
    fmt::print("  low update   {:8.3f} ms  x {}\n", j["ms_low_update"].get<double>(), t.low_updates / episodes);
    fmt::print("  phi update   {:8.3f} ms  x {}\n", j["ms_phi_update"].get<double>(), t.phi_updates / episodes);
    fmt::print("  high update  {:8.3f} ms  x {}\n", j["ms_high_update"].get<double>(), t.high_updates / episodes);
    fmt::print("  acting       {:8.1f} us per step (both levels and phi)\n", j["us_act_per_step"].get<double>());
    fmt::print("  environment  {:8.1f} us per step\n", j["us_env_per_step"].get<double>());
    fmt::print("  step loop    {:8.1f} us per step (all but the end-of-episode updates)\n",
               j["us_loop_per_step"].get<double>());
    fmt::print("  updates run at {:.1f} GFLOP/s\n", j["gflop_per_s"].get<double>());
  });
}

}  // namespace lesson::cli
