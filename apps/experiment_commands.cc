// `lesson sweep` and `lesson plot`.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "commands.h"
#include "lesson/exp/eval_summary.h"
#include "lesson/exp/plot.h"
#include "lesson/exp/sweep.h"
#include "lesson/exp/methods.h"
#include "lesson/util/options.h"

namespace lesson::cli {
namespace {

// This executable, to launch its own `train` for each run.
std::filesystem::path self_binary() { return std::filesystem::read_symlink("/proc/self/exe"); }

std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    if (end > start) out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

void print_sweep_status(const std::string& dir) {
  const auto runs = exp::sweep_status(dir);
  std::map<std::string, int> count;
  for (const auto& r : runs) {
    ++count[r.state];
    std::string line = fmt::format("  {:<24} {:<9}", r.name, r.state);
    if (r.state != "pending") {
      line += fmt::format(" {:>9}/{} steps", r.env_steps, r.total_steps);
      if (!std::isnan(r.last_hard_success)) line += fmt::format("  hard success {:.2f}", r.last_hard_success);
    }
    if (!r.slurm.empty()) line += "  slurm " + r.slurm;
    if (!r.detail.empty()) line += "  " + r.detail;
    fmt::print("{}\n", line);
  }
  std::string summary;
  for (const auto& [state, n] : count) summary += fmt::format("{}{} {}", summary.empty() ? "" : ", ", n, state);
  fmt::print("{}: {} runs: {}\n", dir, runs.size(), summary);
}

}  // namespace

void add_experiment_commands(CLI::App& app) {
  {
    auto* cmd = app.add_subcommand("sweep", "every (method, seed) of a preset, or a plan file's runs, each its own process");
    static exp::SweepOptions o;
    static std::string methods = "lesson", seeds = "0-4", out;
    static std::string status_dir, plan_file, binary;
    cmd->add_option("--status", status_dir,
                    "report each run of the sweep in this directory (pending, running, finished, "
                    "stopped, failed) and exit");
    cmd->add_option("--plan", plan_file,
                    "a TOML file of [[run]] tables (name, preset, method, variant, seed, steps, set, init_from), "
                    "in place of --preset/--methods/--seeds/--variant/--steps; see docs/cli.md");
    cmd->add_option("--lesson", binary,
                    "the lesson executable each run is started with (default: this one), e.g. a copy named by "
                    "its commit");
    cmd->add_option("--preset", o.preset, "task preset (required unless --status or --plan)");
    cmd->add_option("--methods", methods, fmt::format("comma-separated: {}", fmt::join(exp::method_names(), ", ")));
    cmd->add_option("--seeds", seeds, "seeds: 0-9, 1,3,5 or 0-2,7");
    cmd->add_option("--variant", o.variant, "reference or paper")->check(CLI::IsMember({"reference", "paper"}));
    cmd->add_option("--out", out, "sweep directory (one run directory per method and seed; required unless --status)");
    cmd->add_option("--jobs", o.jobs, "runs at a time (default: one per core, one math thread each)");
    cmd->add_option("--steps", o.steps, "total env steps per run (default: the preset's)");
    cmd->add_option("--set", o.sets, "overrides for every run");
    static std::string backend = "local";
    static exp::SlurmOptions slurm;
    cmd->add_option("--backend", backend, "local (processes here) or slurm (one sbatch array)")
        ->check(CLI::IsMember({"local", "slurm"}));
    cmd->add_option("--partition", slurm.partition, "slurm: partition");
    cmd->add_option("--time", slurm.time, "slurm: time limit per task (e.g. 04:00:00)");
    cmd->add_option("--cpus-per-task", slurm.cpus_per_task, "slurm: cores per run (1: one learner thread)")
        ->check(CLI::Range(1, 1024));
    cmd->add_option("--mem", slurm.mem, "slurm: memory per task (e.g. 8G)");
    cmd->add_option("--account", slurm.account, "slurm: account to charge");
    cmd->add_option("--qos", slurm.qos, "slurm: quality of service");
    cmd->add_option("--gres", slurm.gres, "slurm: generic resources per task (e.g. gpu:1)");
    cmd->add_option("--max-running", slurm.throttle, "slurm: at most this many tasks at once (the array's %N)")
        ->check(CLI::Range(1, 1 << 20));
    cmd->add_option("--signal-seconds", slurm.signal_seconds,
                    "slurm: how long before the time limit a task is told to stop with a checkpoint (default 300)")
        ->check(CLI::Range(10, 86400));
    cmd->add_option("--sbatch-arg", slurm.sbatch_args,
                    "slurm: another sbatch option, passed as it is into the script (repeatable), e.g. "
                    "--sbatch-arg=--constraint=avx512");
    cmd->add_flag("--dry-run", slurm.dry_run, "slurm: write and print the script, do not submit it");
    cmd->callback([cmd] {
      if (!status_dir.empty()) {
        print_sweep_status(status_dir);
        return;
      }
      if (out.empty()) throw ConfigError("sweep: --out is required (or --status DIR)");
      o.out = out;
      o.lesson_binary = binary.empty() ? self_binary() : std::filesystem::absolute(binary);
      if (!binary.empty() && (!std::filesystem::is_regular_file(binary) || access(binary.c_str(), X_OK) != 0))
        throw ConfigError(fmt::format("--lesson: '{}' is not an executable file", binary));
      if (!plan_file.empty()) {
        for (const char* given : {"--preset", "--methods", "--seeds", "--variant", "--steps"})
          if (cmd->count(given) > 0)
            throw ConfigError(fmt::format("sweep: {} and --plan do not go together: the plan gives each run its own",
                                          given));
        o.runs = exp::load_plan(plan_file, {.extra_sets = o.sets,
                                            .lesson_binary = binary.empty() ? "" : o.lesson_binary,
                                            .out = o.out});
        o.plan_name = std::filesystem::path(plan_file).stem().string();
      } else {
        if (o.preset.empty()) throw ConfigError("sweep: --preset is required (or --plan FILE, or --status DIR)");
        o.methods = split_commas(methods);
        for (const auto& m : o.methods) {
          const auto names = exp::method_names();
          if (std::find(names.begin(), names.end(), m) == names.end())
            throw ConfigError(fmt::format("--methods: unknown method '{}'; valid: {}", m,
                                          fmt::join(names, ", ")));
        }
        o.seeds = exp::parse_seed_list(seeds);
      }
      if (backend == "slurm") {
        const auto r = exp::submit_slurm(o, slurm);
        fmt::print("slurm sweep: {} runs, {} skipped as finished, {} still queued or running\n", r.runs, r.skipped,
                   r.queued);
        return;
      }
      const auto r = exp::run_sweep(o);
      fmt::print("sweep done: {} runs, {} skipped as finished, {} failed\n", r.runs, r.skipped, r.failed);
      if (r.failed > 0) throw std::runtime_error(fmt::format("{} runs failed", r.failed));
    });
  }
  {
    auto* cmd = app.add_subcommand("plot", "curves over seeds, one line per method, as a PNG");
    static std::vector<std::string> dirs;
    static exp::PlotOptions o;
    static std::string out;
    cmd->add_option("DIR", dirs,
                    "sweep or run directories, logs kept on their own (NAME.eval.csv, progress.csv), or the curves "
                    "that --csv wrote (drawn as they are)")
        ->required();
    cmd->add_option("--out", out, "PNG file")->required();
    cmd->add_option("--metric", o.metric, "auto | hard_success | random_success | coverage")
        ->check(CLI::IsMember({"auto", "hard_success", "random_success", "coverage"}));
    cmd->add_option("--title", o.title, "figure title");
    cmd->add_option("--width", o.width, "pixels")->check(CLI::Range(200, 8000));
    cmd->add_option("--height", o.height, "pixels")->check(CLI::Range(150, 8000));
    static std::string csv;
    cmd->add_option("--csv", csv, "also write the curves (label, x, seeds, mean, 95% band) to this CSV file");
    cmd->add_option("--label", o.labels,
                    "one line label per DIR, in order, for all runs under it (default: the method); "
                    "repeat it or give several after one --label");
    cmd->callback([] {
      o.out = out;
      o.csv = csv;
      std::vector<std::filesystem::path> paths(dirs.begin(), dirs.end());
      exp::plot_runs(paths, o);
      fmt::print("wrote {}{}\n", out, csv.empty() ? "" : " and " + csv);
    });
  }
  {
    auto* cmd = app.add_subcommand(
        "summary", "a results-table row per run from its evaluations: success above 0, best, first >= 0.9, the "
                   "mean over a window of steps, means per stretch");
    static std::vector<std::string> inputs, labels;
    static exp::SummaryOptions o;
    static long from = -1, to = -1, until = -1;
    cmd->add_option("RUN", inputs, "run directories, or eval.csv logs kept on their own")->required();
    cmd->add_option("--label", labels, "one name per RUN (default: its directory's or file's name)");
    cmd->add_option("--threshold", o.threshold, "the success of 'first >=' (default 0.9)")->check(CLI::Range(0.0, 1.0));
    cmd->add_option("--last", o.last, "the window: the evaluations after the last step minus this (default 200000)")
        ->check(CLI::PositiveNumber);
    cmd->add_option("--from", from, "the window's first env step (inclusive; instead of --last)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--to", to, "the window's last env step (inclusive; default: the log's last)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--until", until, "read each log only to this env step (inclusive): runs compared at one budget")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--every", o.every, "also the mean per stretch of this many env steps")->check(CLI::PositiveNumber);
    cmd->add_option("--tail", o.tail, "random-goal success and final distance over the last n evaluations (default 5)")
        ->check(CLI::Range(1, 1000000));
    cmd->callback([] {
      if (!labels.empty() && labels.size() != inputs.size())
        throw std::runtime_error(fmt::format("summary: {} labels for {} runs", labels.size(), inputs.size()));
      if (from >= 0) o.from = from;
      if (to >= 0) o.to = to;
      if (until >= 0) o.until = until;
      if (o.from && o.to && *o.from > *o.to)
        throw std::runtime_error(fmt::format("summary: --from {} is after --to {}", *o.from, *o.to));
      std::vector<exp::EvalSummary> rows;
      for (size_t i = 0; i < inputs.size(); ++i) {
        rows.push_back(exp::summarize_eval_log(inputs[i], o));
        if (!labels.empty()) rows.back().label = labels[i];
      }
      fmt::print("{}", exp::summary_markdown(rows, o));
    });
  }
}

}  // namespace lesson::cli

#include <nlohmann/json.hpp>

#include "lesson/baselines/dco_config.h"
#include "lesson/exp/analysis.h"
#include "lesson/io/atomic_file.h"
#include "lesson/exp/run.h"
#include "lesson/exp/video.h"

namespace lesson::cli {

void add_analysis_commands(CLI::App& app) {
  {
    auto* cmd = app.add_subcommand("slowness", "Table 1: mean ||f(s_t) - f(s_t+1)|| under the run's policy");
    static std::string dir;
    static int transitions = 100, rollouts = 5, states = 5000;
    static uint64_t seed = 0;
    static bool json = false;
    static std::vector<std::string> compare;
    cmd->add_option("RUN", dir, "run directory")->required();
    cmd->add_option("--compare", compare,
                    "another run of the same env whose representation is measured on RUN's transitions (Table 1: "
                    "NOR's f under LESSON's policy); repeatable");
    cmd->add_option("--transitions", transitions, "transitions sampled")->check(CLI::PositiveNumber);
    cmd->add_option("--rollouts", rollouts, "hard-goal rollouts to sample from")->check(CLI::PositiveNumber);
    cmd->add_option("--seed", seed, "seed of the sample and of the random representations");
    cmd->add_option("--states", states, "replay states for what phi follows (R^2 of affine fits)")
        ->check(CLI::PositiveNumber);
    cmd->add_flag("--json", json, "print JSON");
    cmd->callback([] {
      auto trainer = exp::load_run(dir);
      if (!trainer->representation())
        throw std::runtime_error(fmt::format(
            "slowness needs a run with a learned representation (a hierarchical method, nor, emi, or dco once "
            "it has made its first eigenfunction at dco.first_option_steps = {} env steps); {} is a run of "
            "method '{}' at {} env steps",
            trainer->config().section<baselines::DcoConfig>().first_option_steps, dir, trainer->method(), trainer->env_steps()));
      exp::configure_threads(trainer->config().run.threads);
      std::vector<std::unique_ptr<hrl::Agent>> others;
      std::vector<exp::ComparedRun> compared;
      for (const auto& other : compare) {
        others.push_back(exp::load_run(other));
        compared.push_back({other, others.back().get()});
      }
      const auto rows = exp::slowness_table(*trainer, transitions, rollouts, seed, compared);
      // What phi follows, from the episode buffer that hierarchical runs keep.
      auto* hierarchical = dynamic_cast<hrl::Trainer*>(trainer.get());
      const bool buffered = hierarchical && hierarchical->low_replay().size() > 0;  // not an export
      const auto follows =
          buffered ? exp::phi_dependence(*hierarchical, states, seed) : std::vector<exp::DependenceRow>{};
      if (json) {
        nlohmann::json j = nlohmann::json::array(), d = nlohmann::json::array();
        for (const auto& r : rows)
          j.push_back({{"representation", r.representation}, {"slowness", r.slowness},
                       {"relative", r.relative}, {"detail", r.detail}});
        for (const auto& r : follows) d.push_back({{"feature", r.feature}, {"r2", r.r2}});
        fmt::print("{}\n", nlohmann::json{{"run", dir}, {"env_steps", trainer->env_steps()},
                                          {"rows", j}, {"phi_follows", d}}
                               .dump(2));
        return;
      }
      fmt::print("{} at {} env steps ({} transitions from {} hard-goal rollouts)\n", dir,
                 trainer->env_steps(), transitions, rollouts);
      fmt::print("  {:<20} {:>10} {:>10}   {}\n", "representation", "slowness", "/ spread", "");
      for (const auto& r : rows)
        fmt::print("  {:<20} {:10.4f} {:10.4f}   {}\n", r.representation, r.slowness, r.relative, r.detail);
      if (follows.empty()) return;
      fmt::print("what {} follows: R^2 of an affine fit over {} replay states\n", trainer->representation()->name(),
                 states);
      const size_t shown = std::min<size_t>(follows.size(), 8);
      for (size_t i = 0; i < shown; ++i) fmt::print("  {:<20} {:10.3f}\n", follows[i].feature, follows[i].r2);
    });
  }
  {
    auto* cmd = app.add_subcommand(
        "stability", "how far phi moves between evaluations (HESS's stability measure), from the phi snapshots "
                     "that eval.phi_snapshots keeps");
    static std::vector<std::string> dirs, labels;
    static std::string csv, out, title = "phi's change between evaluations on a fixed set of states";
    static int states = 2000;
    static uint64_t seed = 0;
    cmd->add_option("RUN", dirs,
                    "run directories (trained with --set eval.phi_snapshots=true), or CSVs that --csv wrote "
                    "(drawn as they are)")
        ->required();
    cmd->add_option("--label", labels, "one label per run (default: its directory's name)");
    cmd->add_option("--states", states, "replay states phi is compared on")->check(CLI::Range(1, 1'000'000));
    cmd->add_option("--seed", seed, "seed of the state sample");
    cmd->add_option("--csv", csv, "also write the rows as CSV");
    cmd->add_option("--out", out, "PNG of the relative change against env steps");
    cmd->add_option("--title", title, "the figure's title");
    cmd->callback([] {
      if (!labels.empty() && labels.size() != dirs.size())
        throw std::runtime_error(fmt::format("stability: {} labels for {} runs", labels.size(), dirs.size()));
      std::vector<exp::StabilityCurve> curves;
      for (size_t i = 0; i < dirs.size(); ++i) {
        if (std::filesystem::is_regular_file(dirs[i])) {  // an earlier --csv: its curves as they are
          auto kept = exp::read_stability_csv(dirs[i]);
          if (!labels.empty()) {
            if (kept.size() != 1)
              throw std::runtime_error(fmt::format("stability: {} holds {} curves, so one --label cannot name them",
                                                   dirs[i], kept.size()));
            kept.front().label = labels[i];
          }
          for (auto& c : kept) curves.push_back(std::move(c));
          continue;
        }
        const auto snapshots = exp::RunFiles{dirs[i]}.phi_snapshots();
        if (snapshots.size() < 2)
          throw std::runtime_error(fmt::format(
              "stability: {} has {} phi snapshot(s) in checkpoints/; it needs two or more (train or resume it "
              "with --set eval.phi_snapshots=true)",
              dirs[i], snapshots.size()));
        auto trainer = exp::load_hierarchical_run(dirs[i], "stability");
        exp::configure_threads(trainer->config().run.threads);
        const std::string label = labels.empty() ? std::filesystem::path(dirs[i]).filename().string() : labels[i];
        curves.push_back({label, exp::phi_stability(*trainer, snapshots, states, seed)});
        fmt::print("{} ({}, {} snapshots, {} states)\n", dirs[i], trainer->representation()->name(), snapshots.size(),
                   states);
        fmt::print("  {:>12} {:>10} {:>10} {:>10}\n", "env_steps", "change", "spread", "relative");
        for (const auto& r : curves.back().rows)
          fmt::print("  {:>12} {:10.4f} {:10.4f} {:10.4f}\n", r.env_steps, r.change, r.spread, r.relative);
      }
      if (!csv.empty()) io::write_file_atomic(csv, exp::stability_csv(curves));
      if (!out.empty()) exp::plot_stability(curves, out, title);
    });
  }
  {
    auto* cmd = app.add_subcommand(
        "viz", "a hard-goal rollout over the maze and in the method's representation (phi: Figs. 4, 5), or a video of rollouts");
    static std::string dir, out;
    static bool stages = false;
    static exp::VizOptions o;
    static exp::VideoOptions video;
    cmd->add_option("RUN", dir, "run directory")->required();
    cmd->add_option("--out", out, "PNG file");
    cmd->add_option("--video", video.out, "render evaluation rollouts headless into this video (.mp4, .gif, ...)");
    cmd->add_option("--goal", video.goal, "video: hard (the fixed goal) or random (training goals)")
        ->check(CLI::IsMember({"hard", "random"}));
    cmd->add_option("--episodes", video.episodes, "video: rollouts to record")->check(CLI::Range(1, 1000));
    cmd->add_option("--size", video.width, "video: width in pixels (height = 3/4 of it)")
        ->check(CLI::Range(64, 4096));
    cmd->add_flag("--checkpoints", stages,
                  "one phi-space panel per kept checkpoint (train with --set eval.keep_all_checkpoints=true)");
    cmd->add_option("--width", o.width, "pixels")->check(CLI::Range(300, 8000));
    cmd->add_option("--height", o.height, "pixels")->check(CLI::Range(200, 8000));
    cmd->callback([] {
      if (!video.out.empty()) {
        video.width -= video.width % 4;  // even width and height (yuv420p)
        video.height = video.width * 3 / 4;
        const auto r = exp::record_video(dir, video);
        fmt::print("wrote {}: {} episode(s), {} frames, {} reached the goal\n", video.out.string(),
                   video.episodes, r.frames, r.successes);
        if (out.empty()) return;
      }
      if (out.empty()) throw ConfigError("viz needs --out FILE.png or --video FILE.mp4");
      o.out = out;
      if (stages) {
        const exp::RunFiles files{dir};
        std::vector<std::filesystem::path> all;
        for (const auto& e : std::filesystem::directory_iterator(files.checkpoints()))
          if (e.path().filename().string().starts_with("step-")) all.push_back(e.path());
        std::sort(all.begin(), all.end());
        if (all.empty())
          throw std::runtime_error(fmt::format("{} keeps no per-evaluation checkpoints", dir));
        // At most four stages, spread over the run.
        const size_t n = std::min<size_t>(4, all.size());
        for (size_t i = 0; i < n; ++i) o.checkpoints.push_back(all[(all.size() - 1) * i / std::max<size_t>(1, n - 1)]);
      }
      const auto r = exp::draw_rollout(dir, o);
      if (!r.note.empty()) fmt::print("{}\n", r.note);
      fmt::print("wrote {} (the rollout {} the goal)\n", out, r.success ? "reached" : "did not reach");
    });
  }
}

}  // namespace lesson::cli
