// `lesson sweep` and `lesson plot`.
#include <fmt/format.h>
#include <unistd.h>

#include <filesystem>

#include "commands.h"
#include "lesson/exp/plot.h"
#include "lesson/exp/sweep.h"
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

}  // namespace

void add_experiment_commands(CLI::App& app) {
  {
    auto* cmd = app.add_subcommand("sweep", "every (method, seed) of a preset, each its own process");
    static exp::SweepOptions o;
    static std::string methods = "lesson", seeds = "0-4", out;
    cmd->add_option("--preset", o.preset, "task preset")->required();
    cmd->add_option("--methods", methods, "comma-separated: lesson, oracle, lowest-bit, random-bit");
    cmd->add_option("--seeds", seeds, "seeds: 0-9, 1,3,5 or 0-2,7");
    cmd->add_option("--variant", o.variant, "reference or paper")->check(CLI::IsMember({"reference", "paper"}));
    cmd->add_option("--out", out, "sweep directory (one run directory per method and seed)")->required();
    cmd->add_option("--jobs", o.jobs, "runs at a time (default: one per core, one math thread each)");
    cmd->add_option("--steps", o.steps, "total env steps per run (default: the preset's)");
    cmd->add_option("--set", o.sets, "overrides for every run");
    cmd->callback([] {
      o.methods = split_commas(methods);
      for (const auto& m : o.methods)
        if (m != "lesson" && m != "oracle" && m != "lowest-bit" && m != "random-bit")
          throw ConfigError(fmt::format("--methods: unknown method '{}'; valid: lesson, oracle, lowest-bit, random-bit", m));
      o.seeds = exp::parse_seed_list(seeds);
      o.out = out;
      o.lesson_binary = self_binary();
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
    cmd->add_option("DIR", dirs, "sweep or run directories")->required();
    cmd->add_option("--out", out, "PNG file")->required();
    cmd->add_option("--metric", o.metric, "auto | hard_success | random_success | coverage")
        ->check(CLI::IsMember({"auto", "hard_success", "random_success", "coverage"}));
    cmd->add_option("--title", o.title, "figure title");
    cmd->add_option("--width", o.width, "pixels")->check(CLI::Range(200, 8000));
    cmd->add_option("--height", o.height, "pixels")->check(CLI::Range(150, 8000));
    cmd->callback([] {
      o.out = out;
      std::vector<std::filesystem::path> paths(dirs.begin(), dirs.end());
      exp::plot_runs(paths, o);
      fmt::print("wrote {}\n", out);
    });
  }
}

}  // namespace lesson::cli
