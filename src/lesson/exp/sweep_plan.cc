// A sweep's list of runs: preset x methods x seeds, or a plan file's [[run]] tables.
#include <fmt/format.h>
#include <toml++/toml.h>

#include <optional>
#include <set>

#include "lesson/exp/run.h"
#include "lesson/exp/sweep.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/toml_config.h"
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

bool valid_name(const std::string& name) {
  if (name.empty() || name == "." || name == "..") return false;
  for (char c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '_' && c != '-') return false;
  return true;
}

}  // namespace

std::vector<PlannedRun> load_plan(const fs::path& file, const std::vector<std::string>& extra_sets) {
  std::string text;
  try {
    text = io::read_file(file);
  } catch (const std::runtime_error& e) {
    throw ConfigError(fmt::format("plan file: {}", e.what()));
  }
  const std::string source = file.string();
  io::check_toml_text(text, source);
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw ConfigError(fmt::format("{}:{}:{}: {}", source, e.source().begin.line, e.source().begin.column,
                                  e.description()));
  }
  for (const auto& [key, node] : root)
    if (key.str() != "run")
      throw ConfigError(fmt::format("{}: unknown top-level key '{}'; a plan holds [[run]] tables only", source,
                                    key.str()));
  const toml::array* list = root["run"].as_array();
  if (!list || list->empty()) throw ConfigError(fmt::format("{}: no [[run]] tables", source));

  std::vector<PlannedRun> runs;
  std::set<std::string> names;
  for (size_t i = 0; i < list->size(); ++i) {
    const toml::table* t = (*list)[i].as_table();
    const int line = static_cast<int>((*list)[i].source().begin.line);
    if (!t) throw ConfigError(fmt::format("{}:{}: run {} is not a table ([[run]])", source, line, i + 1));
    const std::string where = fmt::format("{}:{}: run {}", source, line, i + 1);
    auto string_of = [&](std::string_view key, const toml::node& n) {
      const auto v = n.value<std::string>();
      if (!n.is_string() || !v) throw ConfigError(fmt::format("{}: '{}' must be a string", where, key));
      return *v;
    };
    auto count_of = [&](std::string_view key, const toml::node& n, long low) {
      const auto v = n.value<int64_t>();
      if (!n.is_integer() || !v || *v < low)
        throw ConfigError(fmt::format("{}: '{}' must be an integer >= {}", where, key, low));
      return static_cast<long>(*v);
    };
    PlannedRun r;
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
        if (!a) throw ConfigError(fmt::format("{}: 'set' must be an array of \"key=value\" strings", where));
        for (const auto& item : *a) r.sets.push_back(string_of("set", item));
      } else {
        throw ConfigError(fmt::format(
            "{}: unknown key '{}'; valid: name, preset, method, variant, seed, steps, set, init_from", where, k));
      }
    }
    if (!valid_name(r.name))
      throw ConfigError(fmt::format("{}: 'name' {} must be a directory name of letters, digits, '.', '_' and '-'",
                                    where, r.name.empty() ? "(missing)" : "'" + r.name + "'"));
    const std::string named = fmt::format("{} ({})", where, r.name);
    if (!names.insert(r.name).second)
      throw ConfigError(fmt::format("{}: another run has the name '{}'", named, r.name));
    if (r.preset.empty()) throw ConfigError(fmt::format("{}: 'preset' is required", named));
    if (!r.init_from.empty()) {
      if (!fs::exists(r.init_from))
        throw ConfigError(fmt::format("{}: init_from '{}' does not exist", named, r.init_from));
      r.init_from = fs::absolute(r.init_from).lexically_normal().string();  // a Slurm task starts elsewhere
    }
    // The whole config, as `lesson train` will resolve it: a bad preset, method, variant or
    // override fails here, before any run starts.
    PresetRequest request{.preset = r.preset,
                          .variant = r.variant,
                          .method = r.method,
                          .seed = r.seed,
                          .steps = r.steps > 0 ? std::optional<long>(r.steps) : std::nullopt,
                          .sets = r.sets};
    request.sets.insert(request.sets.end(), extra_sets.begin(), extra_sets.end());
    try {
      (void)resolve_config(request);
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: {}", named, e.what()));
    }
    runs.push_back(std::move(r));
  }
  return runs;
}

}  // namespace lesson::exp
