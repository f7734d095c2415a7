// A sweep's list of runs: preset x methods x seeds, or a plan file's [[run]] tables.
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <optional>
#include <set>

#include "lesson/exp/process.h"
#include "lesson/exp/run.h"
#include "lesson/exp/sweep.h"
#include "lesson/io/toml_parse.h"
#include "lesson/util/options.h"

namespace lesson::exp {
namespace fs = std::filesystem;

std::vector<PlannedRun> planned_runs(const SweepOptions& o) {
  if (!o.runs.empty()) return o.runs;
  std::vector<PlannedRun> runs;
  for (const auto& m : o.methods)
    for (unsigned long s : o.seeds) {
      PlannedRun r;
      r.name = fmt::format("{}{}-s{}", m, o.variant == "paper" ? "-paper" : "", s);
      r.preset = o.preset;
      r.method = m;
      r.variant = o.variant;
      r.seed = s;
      r.steps = o.steps;
      runs.push_back(std::move(r));
    }
  return runs;
}

namespace {

// A run's directory and its log (NAME.log) sit beside the sweep's own files: names start with a
// letter or digit and do not end as those files do.
bool valid_name(const std::string& name) {
  if (name.empty() || !std::isalnum(static_cast<unsigned char>(name[0]))) return false;
  for (char c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-') return false;
  for (const char* end : {".log", ".json", ".sbatch"})
    if (name.ends_with(end)) return false;
  return true;
}

// `lesson config show` of the run by the executable that will train it (its presets and keys
// are its commit's): the error it prints, or "" if it resolves.
std::string resolve_with(const fs::path& lesson, const PlannedRun& r, const std::vector<std::string>& sets) {
  std::vector<std::string> args = {"config", "show", "--preset", r.preset, "--variant", r.variant};
  if (!r.method.empty()) args.insert(args.end(), {"--method", r.method});
  if (r.steps > 0) args.insert(args.end(), {"--set", fmt::format("run.total_steps={}", r.steps)});
  for (const auto& kv : sets) args.insert(args.end(), {"--set", kv});
  const fs::path log = fs::temp_directory_path() / fmt::format("lesson-plan-check-{}.log", ::getpid());
  fs::remove(log);
  const pid_t pid = spawn(lesson, args, log, {.own_group = false});
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  std::string error;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    error = last_line(log);
    if (error.empty()) error = fmt::format("{} config show failed", lesson.string());
  }
  fs::remove(log);
  return error;
}

}  // namespace

std::vector<PlannedRun> load_plan(const fs::path& file, const PlanCheck& check) {
  const std::string source = file.string();
  const toml::table root = io::parse_toml_file(file, "plan file");
  for (const auto& [key, node] : root)
    if (key.str() != "run")
      throw ConfigError(fmt::format("{}:{}: unknown top-level key '{}'; a plan holds [[run]] tables only", source,
                                    node.source().begin.line, key.str()));
  const toml::array* list = root["run"].as_array();
  if (!list || list->empty()) throw ConfigError(fmt::format("{}: no [[run]] tables", source));

  std::vector<PlannedRun> runs;
  std::set<std::string> names;
  for (size_t i = 0; i < list->size(); ++i) {
    const toml::table* t = (*list)[i].as_table();
    const auto line = (*list)[i].source().begin.line;
    if (!t) throw ConfigError(fmt::format("{}:{}: run {} is not a table ([[run]])", source, line, i + 1));
    PlannedRun r;
    if (const auto* n = t->get("name")) r.name = n->value<std::string>().value_or("");
    const std::string where = fmt::format("run {}{}", i + 1, r.name.empty() ? "" : " (" + r.name + ")");
    // An error about one key names its line.
    auto fail = [&](const toml::node& n, const std::string& what) {
      return ConfigError(fmt::format("{}:{}: {}: {}", source, n.source().begin.line, where, what));
    };
    auto string_of = [&](std::string_view key, const toml::node& n) {
      if (!n.is_string()) throw fail(n, fmt::format("'{}' must be a string", key));
      return *n.value<std::string>();
    };
    auto count_of = [&](std::string_view key, const toml::node& n, long low) {
      const auto v = n.value<int64_t>();
      if (!n.is_integer() || !v || *v < low) throw fail(n, fmt::format("'{}' must be an integer >= {}", key, low));
      return static_cast<long>(*v);
    };
    for (const auto& [key, node] : *t) {
      const std::string k(key.str());
      if (k == "name") r.name = string_of(k, node);
      else if (k == "preset") r.preset = string_of(k, node);
      else if (k == "method") r.method = string_of(k, node);
      else if (k == "variant") r.variant = string_of(k, node);
      else if (k == "init_from") r.init_from = string_of(k, node);
      else if (k == "seed") r.seed = static_cast<unsigned long>(count_of(k, node, 0));
      else if (k == "steps") r.steps = count_of(k, node, 1);
      else if (k == "set") {
        const toml::array* a = node.as_array();
        if (!a || a->size() > io::kMaxTomlArray)
          throw fail(node, fmt::format("'set' must be an array of at most {} \"key=value\" strings", io::kMaxTomlArray));
        for (const auto& item : *a) r.sets.push_back(string_of("set", item));
      } else {
        throw fail(node, fmt::format("unknown key '{}'; valid: name, preset, method, variant, seed, steps, set, "
                                     "init_from", k));
      }
    }
    const std::string at = fmt::format("{}:{}: {}", source, line, where);
    if (!valid_name(r.name))
      throw ConfigError(fmt::format("{}: 'name' {} must start with a letter or digit, hold only letters, digits, "
                                    "'.', '_' and '-', and not end in .log, .json or .sbatch",
                                    at, r.name.empty() ? "(missing)" : "'" + r.name + "'"));
    if (!names.insert(r.name).second) throw ConfigError(fmt::format("{}: another run has the name '{}'", at, r.name));
    if (r.preset.empty()) throw ConfigError(fmt::format("{}: 'preset' is required", at));
    // A run that exists already is only resumed (init_from played its part when it started).
    const bool started = !check.out.empty() && fs::exists(check.out / r.name / "config.toml");
    if (!r.init_from.empty() && !started) {
      if (!fs::exists(r.init_from)) throw ConfigError(fmt::format("{}: init_from '{}' does not exist", at, r.init_from));
      r.init_from = fs::absolute(r.init_from).lexically_normal().string();  // a Slurm task starts elsewhere
    }
    // The whole config, as `lesson train` will resolve it: a bad preset, method, variant or
    // override fails here, before any run starts.
    std::vector<std::string> sets = r.sets;
    sets.insert(sets.end(), check.extra_sets.begin(), check.extra_sets.end());
    if (!check.lesson_binary.empty()) {
      if (const std::string error = resolve_with(check.lesson_binary, r, sets); !error.empty())
        throw ConfigError(fmt::format("{} (checked with {}): {}", at, check.lesson_binary.string(), error));
    } else {
      try {
        (void)resolve_config({.preset = r.preset, .variant = r.variant, .method = r.method,
                              .seed = r.seed ? std::optional<uint64_t>(*r.seed) : std::nullopt,
                              .steps = r.steps > 0 ? std::optional<long>(r.steps) : std::nullopt, .sets = sets});
      } catch (const ConfigError& e) {
        throw ConfigError(fmt::format("{}: {}", at, e.what()));
      }
    }
    runs.push_back(std::move(r));
  }
  return runs;
}

}  // namespace lesson::exp
