// `lesson env ...` and `lesson bench env`.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "lesson/envs/maze/maze_env.h"
#include "lesson/envs/nchain.h"
#include "lesson/envs/registry.h"
#include "lesson/exp/bench.h"
#include "lesson/exp/env_rollout.h"

namespace lesson::cli {
namespace {

using envs::EnvOptions;
using envs::GoalEnv;

// Validates the name (error lists the valid ones) and applies --option k=v assignments.
std::unique_ptr<GoalEnv> make_env_from_cli(const std::string& name,
                                           const std::vector<std::string>& assignments) {
  EnvOptions options;
  OptionBinder binder;
  options.bind(binder);
  binder.apply(assignments);
  return envs::make_env(name, options);
}

void add_env_options_flag(CLI::App* cmd, std::vector<std::string>* assignments) {
  cmd->add_option("--option,-o", *assignments,
                  "environment option key=value (see `lesson env options`)");
}

std::string format_box(const envs::BoxSpace& box) {
  std::vector<std::string> parts;
  for (size_t i = 0; i < box.dim(); ++i) parts.push_back(fmt::format("[{:g}, {:g}]", box.low[i], box.high[i]));
  bool uniform = true;
  for (size_t i = 1; i < box.dim(); ++i)
    uniform &= box.low[i] == box.low[0] && box.high[i] == box.high[0];
  if (box.dim() > 0 && uniform) return fmt::format("{} x {}", box.dim(), parts[0]);
  return fmt::format("{} : {}", box.dim(), fmt::join(parts, " "));
}

// Uniform random actions in the env's action box, from their own seeded stream.
void show(const std::string& name, const std::vector<std::string>& assignments) {
  auto env = make_env_from_cli(name, assignments);
  const auto& s = env->spec();
  fmt::print("{}\n", s.name);
  fmt::print("  observation     {}\n", format_box(s.observation));
  fmt::print("  achieved_goal   {}\n", format_box(s.achieved_goal));
  fmt::print("  desired_goal    {}\n", format_box(s.desired_goal));
  fmt::print("  action          {}   (agents scale by action_max = {:g})\n", format_box(s.action),
             s.action_max);
  fmt::print("  episode length  {}\n", s.max_episode_steps);
  if (auto* maze = dynamic_cast<envs::maze::MazeEnv*>(env.get())) {
    const auto& l = maze->layout();
    fmt::print("  robot           {} (frame_skip {})\n", maze->robot().name(),
               maze->robot().frame_skip());
    fmt::print("  layout          {} ({}x{} cells, {:g} units each{})\n", l.name(), l.rows(),
               l.cols(), l.scaling(), l.elevated() ? ", elevated floor" : "");
    fmt::print("  hard goal       ({:g})\n", fmt::join(l.hard_goal(), ", "));
    fmt::print("  training goals  uniform over x in [{:g}, {:g}], y in [{:g}, {:g}], not on walls{}\n",
               l.x_low(), l.x_high(), l.y_low(), l.y_high(), l.elevated() ? " or chasms; z = goal z" : "");
    fmt::print("  reward          -0.1 * distance; success when distance < {:g}{}\n",
               s.success_distance, l.goal_dim() == 3 ? " (x, y, z)" : " (x, y)");
    if (maze->config().images) fmt::print("  images          x, y zeroed; 5x5x3 top-down view appended\n");
    fmt::print("\n{}", l.draw());
  } else if (auto* chain = dynamic_cast<envs::NChain*>(env.get())) {
    const int n = static_cast<int>(s.desired_goal.dim());
    fmt::print("  chain           {} states, binary observation (LSB first), slip {:g}\n", n, chain->slip());
    fmt::print("  reward          {:g} for a step back, {:g} at the last state (success)\n",
               envs::NChain::kSmallReward, envs::NChain::kLargeReward);
    fmt::print("\n  0 - 1 - 2 - ... - {}   (start at 0; action > 0 moves right, < 0 left)\n", n - 1);
  }
}

void rollout(const std::string& name, const std::vector<std::string>& assignments, long steps,
             uint64_t seed, bool json) {
  auto env = make_env_from_cli(name, assignments);
  const exp::RandomRollout r = exp::random_rollout(*env, steps, seed);
  if (json) {
    nlohmann::json j{{"env", name},           {"steps", steps},
                     {"seed", seed},          {"episodes", r.episodes},
                     {"final_position", r.final_position},
                     {"reward_sum", r.reward_sum}, {"successes", r.successes},
                     {"env_steps_per_s", r.steps_per_s()}};
    if (r.coverage) j["coverage"] = *r.coverage;
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}: {} steps ({} episodes), seed {}\n", name, steps, r.episodes, seed);
    fmt::print("  final position  ({:.4f})\n", fmt::join(r.final_position, ", "));
    fmt::print("  reward sum      {:.4f}\n", r.reward_sum);
    fmt::print("  success steps   {}\n", r.successes);
    if (r.coverage) fmt::print("  coverage        {:.4f}\n", *r.coverage);
    fmt::print("  env steps/s     {:.0f}\n", r.steps_per_s());
  }
}

void list_options() {
  EnvOptions options;
  OptionBinder binder;
  options.bind(binder);
  for (const auto& d : binder.docs())
    fmt::print("{:<26} {:<12} default {:<8} {}\n", d.key, d.type, d.current, d.doc);
}

}  // namespace

void add_env_commands(CLI::App& app) {
  auto* env = app.add_subcommand("env", "inspect and run the paper's environments");
  env->require_subcommand(1);

  env->add_subcommand("list", "print the environment names, one per line")->callback([] {
    for (const auto& n : envs::env_names()) fmt::print("{}\n", n);
  });

  env->add_subcommand("options", "print every environment option with its default")
      ->callback(list_options);

  auto names = envs::env_names();
  {
    auto* cmd = env->add_subcommand("show", "dimensions, bounds, hard goal and layout");
    static std::string name;
    static std::vector<std::string> assignments;
    cmd->add_option("NAME", name, "environment")->required()->check(CLI::IsMember(names));
    add_env_options_flag(cmd, &assignments);
    cmd->callback([] { show(name, assignments); });
  }
  {
    auto* cmd = env->add_subcommand("mjcf", "print the generated MJCF (open it in MuJoCo's viewer)");
    static std::string name;
    static std::vector<std::string> assignments;
    cmd->add_option("NAME", name, "environment")->required()->check(CLI::IsMember(names));
    add_env_options_flag(cmd, &assignments);
    cmd->callback([] {
      auto e = make_env_from_cli(name, assignments);
      auto* maze = dynamic_cast<envs::maze::MazeEnv*>(e.get());
      if (!maze) throw std::invalid_argument(fmt::format("{} is not a MuJoCo environment", name));
      fmt::print("{}", maze->mjcf());
    });
  }
  {
    auto* cmd = env->add_subcommand("rollout", "random actions; final position, rewards, speed");
    static std::string name;
    static std::vector<std::string> assignments;
    static long steps = 1000;
    static uint64_t seed = 0;
    static bool json = false;
    cmd->add_option("NAME", name, "environment")->required()->check(CLI::IsMember(names));
    cmd->add_option("--steps", steps, "env steps")->check(CLI::PositiveNumber);
    cmd->add_option("--seed", seed, "seed of the env and of the random actions");
    cmd->add_flag("--json", json, "print JSON");
    add_env_options_flag(cmd, &assignments);
    cmd->callback([] { rollout(name, assignments, steps, seed, json); });
  }
}

void add_bench_commands(CLI::App& app) {
  auto* bench = app.add_subcommand("bench", "measure throughput");
  bench->require_subcommand(1);
  add_bench_train_command(bench);
  auto* cmd = bench->add_subcommand("env", "env steps/s vs bare mj_step steps/s per MuJoCo env");
  static bool json = false;
  static long steps = 3000;
  static int rounds = 3;
  static std::vector<std::string> only;
  cmd->add_flag("--json", json, "print JSON");
  cmd->add_option("--steps", steps, "env steps per round")->check(CLI::PositiveNumber);
  cmd->add_option("--rounds", rounds, "alternating rounds; the best counts")->check(CLI::PositiveNumber);
  cmd->add_option("--env", only, "only these environments")->check(CLI::IsMember(envs::env_names()));
  cmd->callback([] {
    for (const auto& n : only)
      if (!envs::is_maze_env(n))
        throw std::invalid_argument(fmt::format("bench env --env {}: only the MuJoCo environments are timed here "
                                                "(against bare mj_step); {} is not one", n, n));
    std::vector<exp::EnvThroughput> rows;
    for (const auto& n : envs::env_names()) {
      if (!envs::is_maze_env(n)) continue;
      if (!only.empty() && std::find(only.begin(), only.end(), n) == only.end()) continue;
      rows.push_back(exp::env_throughput(n, steps, rounds));
      if (!json) {
        const auto& r = rows.back();
        fmt::print("{:<16} env {:>8.0f} steps/s   bare {:>8.0f} steps/s   env/bare {:.3f}\n",
                   r.env, r.env_steps_per_s, r.bare_steps_per_s,
                   r.env_steps_per_s / r.bare_steps_per_s);
      }
    }
    if (json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& r : rows)
        j.push_back({{"env", r.env},
                     {"env_steps_per_s", r.env_steps_per_s},
                     {"bare_steps_per_s", r.bare_steps_per_s}});
      fmt::print("{}\n", j.dump(2));
    }
  });
}

}  // namespace lesson::cli
