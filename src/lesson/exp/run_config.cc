// Presets (built in, or from LESSON_CONFIGS), the resolution of a run's config from a preset,
// a method and --set, and the run's config.toml both ways (its format and the keys added since).
#include "lesson/exp/run.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdlib>
#include <set>

#include "lesson/exp/methods.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/toml_config.h"

namespace lesson::exp {
namespace fs = std::filesystem;

namespace {

const char* configs_override() { return std::getenv("LESSON_CONFIGS"); }

std::string read_text(const fs::path& path) {
  try {
    return io::read_file(path);
  } catch (const std::runtime_error& e) {
    throw ConfigError(fmt::format("preset file: {}", e.what()));
  }
}

}  // namespace

std::vector<std::string> preset_names() {
  std::vector<std::string> names;
  if (const char* dir = configs_override()) {
    if (fs::is_directory(dir))
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".toml") names.push_back(e.path().stem().string());
  } else {
    for (const BuiltInPreset& p : built_in_presets()) names.emplace_back(p.name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

PresetSource preset_source(const std::string& preset) {
  if (preset.find('/') != std::string::npos || preset.ends_with(".toml")) {
    if (!fs::exists(preset)) throw ConfigError(fmt::format("preset file '{}' does not exist", preset));
    return {preset, read_text(preset)};
  }
  if (const char* dir = configs_override()) {
    const fs::path p = fs::path(dir) / (preset + ".toml");
    if (fs::exists(p)) return {p.string(), read_text(p)};
  } else {
    for (const BuiltInPreset& p : built_in_presets())
      if (preset == p.name) return {fmt::format("preset '{}' (built in)", preset), p.text};
  }
  std::string valid;
  for (const auto& n : preset_names()) valid += (valid.empty() ? "" : ", ") + n;
  throw ConfigError(fmt::format("unknown preset '{}'{}; valid: {}", preset,
                                configs_override() ? fmt::format(" (looked in {})", configs_override()) : "",
                                valid));
}

hrl::TrainConfig resolve_config(const PresetRequest& r) {
  if (r.variant != "reference" && r.variant != "paper")
    throw ConfigError(fmt::format("unknown variant '{}'; valid: reference, paper", r.variant));
  hrl::TrainConfig config;
  OptionBinder binder;
  bind_config(config, binder);
  const PresetSource source = preset_source(r.preset);
  const io::FlatConfig flat = io::flatten_toml_string(source.text, source.origin);
  auto apply = [&](const std::string& key, const std::string& value) {
    try {
      binder.set(key, value);
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: {}", source.origin, e.what()));
    }
  };
  for (const auto& [k, v] : flat)
    if (!k.starts_with("paper.")) apply(k, v);
  if (r.variant == "paper")
    for (const auto& [k, v] : flat)
      if (k.starts_with("paper.")) apply(k.substr(6), v);
  if (!r.method.empty()) binder.set("phi.method", r.method);
  if (r.seed) config.run.seed = *r.seed;
  if (r.steps) config.run.total_steps = *r.steps;
  binder.apply(r.sets);  // first for the method, which --set phi.method may name
  const auto defaults = method_defaults(config.phi.method);
  if (!defaults.empty()) {
    for (const auto& [k, v] : defaults) binder.set(k, v);
    binder.apply(r.sets);  // the user's values over the method's
  }
  return config;
}

std::string config_to_toml(hrl::TrainConfig& config) {
  OptionBinder binder;
  bind_config(config, binder);
  io::FlatConfig flat{{std::string(kConfigFormatKey), std::to_string(kConfigFormat)}};
  for (const auto& d : binder.docs()) flat.emplace_back(d.key, d.current);
  return io::to_toml(flat, binder.string_keys());
}

hrl::TrainConfig config_from_toml_file(const fs::path& path) {
  hrl::TrainConfig config;
  OptionBinder binder;
  bind_config(config, binder);
  io::FlatConfig flat = io::flatten_toml_file(path);
  // The format version: absent (0) in the files of lessons before it was written, whose configs
  // held every key of format 1 all the same.
  int format = 0;
  for (auto it = flat.begin(); it != flat.end(); ++it) {
    if (it->first != kConfigFormatKey) continue;
    format = -1;
    for (int f = 1; f <= kConfigFormat; ++f)
      if (it->second == std::to_string(f)) format = f;
    if (format < 0)
      throw ConfigError(fmt::format("{}: {} = {}, but this lesson reads formats up to {} (a newer lesson wrote it?)",
                                    path.string(), kConfigFormatKey, it->second, kConfigFormat));
    flat.erase(it);
    break;
  }
  std::set<std::string> given;
  for (const auto& [k, v] : flat) {
    try {
      binder.set(k, v);
    } catch (const ConfigError& e) {
      throw ConfigError(fmt::format("{}: {}", path.string(), e.what()));
    }
    given.insert(k);
  }
  // A run's config is complete (config_to_toml writes every key): a missing key means a damaged
  // or hand-cut file, and filling it with a built-in default would train something else.
  std::vector<std::string> all;
  for (const auto& d : binder.docs()) all.push_back(d.key);
  const std::vector<std::string> missing = missing_config_keys(all, given, format);
  if (!missing.empty())
    throw ConfigError(fmt::format(
        "{} is not a complete run config: {} of its {} keys are missing ({}{}); a run's config.toml holds every "
        "key as the run resolved it, so this one was damaged or cut by hand",
        path.string(), missing.size(), binder.docs().size(),
        fmt::join(missing.begin(), missing.begin() + std::min<size_t>(missing.size(), 5), ", "),
        missing.size() > 5 ? ", ..." : ""));
  return config;
}

std::vector<std::string> missing_config_keys(const std::vector<std::string>& all, const std::set<std::string>& given,
                                             int format, std::span<const AddedKey> added) {
  std::vector<std::string> missing;
  for (const std::string& key : all) {
    if (given.count(key)) continue;
    const bool newer = std::any_of(added.begin(), added.end(),
                                   [&](const AddedKey& a) { return a.key == key && a.format > std::max(format, 1); });
    if (!newer) missing.push_back(key);
  }
  return missing;
}

}  // namespace lesson::exp
