// `lesson train`, `lesson eval`, `lesson config keys|show`.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <chrono>
#include <ctime>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.h"
#include "lesson/exp/analysis.h"
#include "lesson/exp/guard.h"
#include "lesson/exp/run.h"
#include "lesson/exp/methods.h"
#include "lesson/exp/process.h"

namespace lesson::cli {
namespace {
namespace fs = std::filesystem;

std::string default_out(const exp::PresetRequest& r, const hrl::TrainConfig& c) {
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", std::localtime(&now));
  const std::string preset = std::filesystem::path(r.preset).stem().string();
  return fmt::format("runs/{}-{}{}-s{}-{}", preset, c.phi.method,
                     r.variant == "paper" ? "-paper" : "", c.run.seed, stamp);
}

// A whole number in [low, high], or the message that names the value and the range
// (CLI11's own checks print DBL_MAX for "positive", and clamp or wrap what does not fit).
CLI::Validator whole_number(unsigned long long low, unsigned long long high) {
  return CLI::Validator(
      [=](const std::string& text) -> std::string {
        unsigned long long v = 0;
        const char* end = text.data() + text.size();
        auto [ptr, ec] = std::from_chars(text.data(), end, v);
        if (text.empty() || ec != std::errc() || ptr != end || v < low || v > high)
          return fmt::format("'{}' is not a whole number from {} to {}", text, low, high);
        return "";
      },
      fmt::format("INT in [{}, {}]", low, high));
}

// The environment steps a run may be asked for: far more than any run takes, and exact in a
// double (progress.csv) and a long.
constexpr unsigned long long kMaxSteps = 1'000'000'000'000ULL;

void print_result(const exp::TrainResult& r, const std::string& out) {
  fmt::print("{}: {} episodes, {} env steps in {:.0f} s{}; last hard-goal success {}\n", out,
             r.episodes, r.env_steps, r.wall_seconds, r.finished ? "" : " (stopped early)",
             std::isnan(r.last_hard_success) ? std::string("none yet") : fmt::format("{:.2f}", r.last_hard_success));
  if (r.stopped_by != 0)
    throw exp::StoppedBySignal(
        r.stopped_by,
        fmt::format("stopped by {} after episode {} (env step {}), checkpoint written; continue "
                    "with: lesson train --resume {}",
                    exp::signal_name(r.stopped_by), r.episodes, r.env_steps, exp::shell_word(out)));
}

}  // namespace

void add_train_commands(CLI::App& app) {
  {
    auto* cmd = app.add_subcommand("train", "train an agent from a preset, or resume a run");
    static exp::PresetRequest req;
    static std::string out, resume, init_from;
    static std::optional<uint64_t> seed;
    static std::optional<long> steps;
    static bool quiet = false;
    cmd->add_option("--preset", req.preset,
                    fmt::format("task preset: {} (configs/<name>.toml, built in; LESSON_CONFIGS=DIR reads DIR), or a "
                                ".toml path",
                                fmt::join(exp::preset_names(), ", ")));
    cmd->add_option("--method", req.method, "method: a subgoal space or a baseline")
        ->check(CLI::IsMember(exp::method_names()));
    cmd->add_option("--variant", req.variant, "reference (default: the reference code's settings) or paper (Appendix B)")
        ->check(CLI::IsMember({"reference", "paper"}));
    cmd->add_option("--seed", seed, "run seed (default: the preset's run.seed, 125 for the mazes and 160 for nchain)")
        ->check(whole_number(0, UINT64_MAX));
    cmd->add_option("--steps", steps, "total env steps (with --resume: a new total)")
        ->check(whole_number(1, kMaxSteps));
    cmd->add_option("--out", out, "run directory (default runs/<preset>-<method>[-paper]-s<seed>-<YYYYmmdd-HHMMSS>)")
        ->check(CLI::Validator([](const std::string& v) { return v.empty() ? "an empty path" : ""; }, "DIR"));
    cmd->add_option("--set", req.sets,
                    "override any key: section.key=value (see `lesson config keys`); with --resume only "
                    "run.learner_threads and eval.phi_snapshots (exp::kResumeKeys)");
    cmd->add_option("--resume", resume, "continue the run in this directory from its latest checkpoint");
    cmd->add_option("--init-from", init_from, "transfer: initialise phi and the low level from this run");
    cmd->add_flag("--quiet", quiet, "no live progress line");
    cmd->callback([cmd] {
      exp::TrainOptions o;
      o.progress = !quiet;
      o.total_steps = steps;
      if (!resume.empty()) {
        // What the run's config.toml and directory already fix is refused, not quietly ignored.
        for (const char* fixed : {"--preset", "--seed", "--method", "--variant", "--out", "--init-from"})
          if (cmd->count(fixed) > 0)
            throw ConfigError(fmt::format(
                "--resume continues a run as configured in its config.toml; it takes no {} (only --steps, --set "
                "{} and --quiet)",
                fixed, fmt::join(exp::kResumeKeys, " / ")));
        o.resume_sets = req.sets;  // exp::kResumeKeys only; others refused
        o.out = resume;
        o.resume = true;
        const auto r = exp::train_run(hrl::TrainConfig{}, o);
        print_result(r, resume);
        return;
      }
      if (req.preset.empty()) throw ConfigError("--preset is required (or --resume DIR)");
      req.seed = seed;
      req.steps = steps;
      hrl::TrainConfig config = exp::resolve_config(req);
      o.out = out.empty() ? default_out(req, config) : out;
      if (!init_from.empty()) o.init_from = init_from;
      fmt::print(stderr, "training {} ({}, {}, seed {}) into {}\n", config.run.env, config.phi.method,
                 req.variant, config.run.seed, o.out.string());
      const auto r = exp::train_run(config, o);
      print_result(r, o.out.string());
    });
  }
  {
    auto* cmd = app.add_subcommand("eval", "evaluate a run's latest checkpoint, or one it kept");
    static std::string dir, checkpoint, swap;
    static int episodes = 10;
    static bool json = false, hard_only = false, low_target = false;
    cmd->add_option("DIR", dir, "run directory")->required();
    cmd->add_option("--checkpoint", checkpoint,
                    "a checkpoint file of the run (eval.keep_all_checkpoints keeps one per evaluation)");
    cmd->add_option("--swap", swap,
                    "another checkpoint of the run: evaluate every mix of the two, each part "
                    "(phi, low, high) from either");
    cmd->add_option("--episodes", episodes, "rollouts per success rate")->check(CLI::PositiveNumber);
    cmd->add_flag("--low-target-actor", low_target,
                  "act with the low level's target (Polyak-averaged) actor instead of its online one "
                  "(DDPG low levels; a diagnostic)");
    cmd->add_flag("--hard-only", hard_only, "with --swap: the hard goal only (half the rollouts)");
    cmd->add_flag("--json", json, "print JSON");
    cmd->callback([] {
      if (!swap.empty() && low_target) throw ConfigError("--low-target-actor does not combine with --swap");
      if (swap.empty() && hard_only) throw ConfigError("--hard-only goes with --swap");
      if (!swap.empty()) {
        const fs::path a = checkpoint.empty() ? exp::RunFiles{dir}.latest() : fs::path(checkpoint);
        const exp::SwapTable t = exp::swap_parts(dir, a, swap, episodes, hard_only);
        nlohmann::json rows = nlohmann::json::array();
        for (const auto& r : t.rows)
          rows.push_back({{"from_b", r.from_b},
                          {"hard_success", r.hard.success},
                          {"hard_final_distance", r.hard.final_distance},
                          {"random_success", r.random.success},
                          {"random_final_distance", r.random.final_distance}});
        if (json) {
          fmt::print("{}\n", nlohmann::json{{"run", dir},
                                            {"a", a.string()},
                                            {"b", swap},
                                            {"a_env_steps", t.a_steps},
                                            {"b_env_steps", t.b_steps},
                                            {"episodes", episodes},
                                            {"rows", rows}}
                                 .dump(2));
          return;
        }
        fmt::print("a = {} env steps ({}), b = {} env steps ({}); {} rollouts per goal kind\n",
                   t.a_steps, a.string(), t.b_steps, swap, episodes);
        for (const auto& p : t.parts) fmt::print("{:<6}", p);
        fmt::print("hard success  final distance  random success\n");
        for (const auto& r : t.rows) {
          for (const auto& p : t.parts)
            fmt::print("{:<6}", std::find(r.from_b.begin(), r.from_b.end(), p) != r.from_b.end() ? "b" : "a");
          fmt::print("{:>12.2f}  {:>14.2f}  {:>14.2f}\n", r.hard.success, r.hard.final_distance,
                     r.random.success);
        }
        return;
      }
      auto trainer = exp::load_run(dir, checkpoint);
      exp::configure_threads(trainer->config().run.threads);
      if (low_target) {
        auto* t = dynamic_cast<hrl::Trainer*>(trainer.get());
        auto* ddpg = t ? dynamic_cast<hrl::DdpgLowLevel*>(&t->low()) : nullptr;
        if (!ddpg)
          throw ConfigError(fmt::format("--low-target-actor needs a hierarchical run with a DDPG low level "
                                        "(low.algo = ddpg); {} has none", dir));
        ddpg->ddpg().actor_params().copy_from(ddpg->ddpg().actor_target_params());
      }
      // One rollout at a time (the same draws in the same order as evaluate_success over all
      // of them), with a progress line on a terminal.
      const bool tty = ::isatty(2) != 0;
      auto evaluate = [&](envs::GoalEnv& env, const char* what) {
        hrl::Agent::Evaluation sum{0, 0};
        for (int i = 0; i < episodes; ++i) {
          if (tty) fmt::print(stderr, "\r  {} goal: rollout {}/{}", what, i + 1, episodes);
          const auto one = trainer->evaluate_success(env, 1);
          sum.success += one.success;
          sum.final_distance += one.final_distance;
        }
        if (tty) fmt::print(stderr, "\r\033[K");
        return hrl::Agent::Evaluation{sum.success / episodes, sum.final_distance / episodes};
      };
      const auto hard = evaluate(trainer->test_env(), "hard");
      const auto random = evaluate(trainer->random_goal_env(), "random");
      if (json) {
        fmt::print("{}\n", nlohmann::json{{"run", dir},
                                          {"episodes", episodes},
                                          {"env_steps", trainer->env_steps()},
                                          {"hard_success", hard.success},
                                          {"hard_final_distance", hard.final_distance},
                                          {"random_success", random.success},
                                          {"random_final_distance", random.final_distance}}
                               .dump(2));
      } else {
        fmt::print("{} at {} env steps: hard_success {:.2f} (final distance {:.2f}), random_success "
                   "{:.2f} ({} rollouts each)\n",
                   dir, trainer->env_steps(), hard.success, hard.final_distance, random.success, episodes);
      }
    });
  }
  {
    auto* cmd = app.add_subcommand("export", "a run's trained agent without its replay buffers, to keep or share");
    static std::string dir, out, checkpoint;
    cmd->add_option("RUN", dir, "run directory")->required();
    cmd->add_option("--out", out, "the new run directory (must not exist)")->required();
    cmd->add_option("--checkpoint", checkpoint, "a checkpoint file of the run instead of its latest");
    cmd->callback([] {
      const exp::ExportResult r = exp::export_run(dir, out, checkpoint);
      fmt::print("exported {} at {} env steps to {}: checkpoint {:.1f} MB (the run's: {:.1f} MB); it evaluates, "
                 "renders and compares (lesson slowness --compare), and does not resume\n",
                 dir, r.env_steps, out, r.export_bytes / 1e6, r.run_checkpoint_bytes / 1e6);
    });
  }
  {
    auto* cfg = app.add_subcommand("config", "presets and configuration keys");
    cfg->require_subcommand(1);
    cfg->add_subcommand("keys", "every configuration key with its type, default and meaning")
        ->callback([] {
          hrl::TrainConfig c;
          OptionBinder b;
          exp::bind_config(c, b);
          for (const auto& d : b.docs())
            fmt::print("{:<28} {:<14} {:<22} {}\n", d.key, d.type, d.current, d.doc);
        });
    cfg->add_subcommand("presets", "the preset names")->callback([] {
      for (const auto& n : exp::preset_names()) fmt::print("{}\n", n);
    });
    auto* show = cfg->add_subcommand("show", "the resolved configuration of a preset, as TOML");
    static exp::PresetRequest req;
    show->add_option("--preset", req.preset, "preset")->required();
    show->add_option("--variant", req.variant, "reference or paper")
        ->check(CLI::IsMember({"reference", "paper"}));
    show->add_option("--method", req.method, "method: a subgoal space or a baseline");
    show->add_option("--set", req.sets, "overrides");
    show->callback([] {
      hrl::TrainConfig c = exp::resolve_config(req);
      fmt::print("{}", exp::config_to_toml(c));
    });
  }
}

}  // namespace lesson::cli
