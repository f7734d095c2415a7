#include "lesson/exp/run.h"

#include <ATen/Context.h>
#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <pthread.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <future>
#include <optional>
#include <set>
#include <nlohmann/json.hpp>

#include "lesson/concurrency/machine.h"
#include "lesson/exp/guard.h"
#include "lesson/exp/memory.h"
#include "lesson/exp/methods.h"
#include "lesson/envs/registry.h"
#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/event_writer.h"
#include "lesson/io/progress.h"
#include "lesson/util/version.h"

namespace lesson::exp {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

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

fs::path RunFiles::phi_snapshot(long env_steps) const {
  return checkpoints() / fmt::format("phi-step-{:010d}.ckpt", env_steps);
}

std::vector<fs::path> RunFiles::phi_snapshots() const {
  std::vector<fs::path> found;
  if (!fs::is_directory(checkpoints())) return found;
  for (const auto& entry : fs::directory_iterator(checkpoints())) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with("phi-step-") && name.ends_with(".ckpt")) found.push_back(entry.path());
  }
  std::sort(found.begin(), found.end());  // zero-padded steps: name order is step order
  return found;
}

void check_run_files(const RunFiles& files) {
  auto ours = [](const std::string& name) {
    return name == "config.toml" || name == "progress.csv" || name == "eval.csv" || name == "summary.json" ||
           name == "train.lock" || name == "checkpoints" || name.starts_with("events.out.tfevents.");
  };
  std::error_code ec;
  for (const fs::path& dir : {files.dir, files.checkpoints()}) {
    if (!fs::is_directory(fs::symlink_status(dir, ec))) {
      if (dir != files.dir) io::refuse_symlink(dir);  // checkpoints/ must be a directory of the run's own
      continue;
    }
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (dir == files.dir && !ours(name)) continue;
      io::refuse_symlink(entry.path());
    }
  }
}

void remove_stale_temporaries(const RunFiles& files) {
  // io::TempFile's names: ".<file>.tmp.XXXXXX", left behind only by a process killed mid-write.
  std::error_code ec;
  for (const fs::path& dir : {files.dir, files.checkpoints()}) {
    if (!fs::is_directory(fs::symlink_status(dir, ec))) continue;
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name.starts_with(".") && name.find(".tmp.") != std::string::npos &&
          fs::is_regular_file(fs::symlink_status(entry.path(), ec)))
        fs::remove(entry.path(), ec);
    }
  }
}

void configure_threads(int threads) {
  at::set_num_threads(threads);
  // Denormal floats (tiny gradients, Adam's second moments under weight decay) make every
  // float op ~100x slower on x86; flushing them to zero changes nothing that matters here.
  at::globalContext().setFlushDenormal(true);
  // OpenBLAS keeps its own pool; without this, OpenMP and OpenBLAS threads fight over two cores.
  using SetThreads = void (*)(int);
  if (auto* f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads")))
    f(threads);
}

namespace {

// A log's columns, one table: each column's name beside how its value is read, so the two
// cannot drift apart. The wall-clock columns (named wall_*) come last.
template <class Stats>
struct Column {
  const char* name;
  double (*value)(const Stats&);
};
#define LESSON_COLUMN(S, field) \
  Column<S> { #field, [](const S& s) { return static_cast<double>(s.field); } }

const std::vector<Column<hrl::EpisodeStats>>& progress_table() {
  using S = hrl::EpisodeStats;
  static const std::vector<Column<S>> t = {
      LESSON_COLUMN(S, episode),          LESSON_COLUMN(S, env_steps),
      LESSON_COLUMN(S, phi_loss),         LESSON_COLUMN(S, phi_slowness),
      LESSON_COLUMN(S, phi_push),         LESSON_COLUMN(S, phi_hinge_active),
      LESSON_COLUMN(S, phi_updates),      LESSON_COLUMN(S, low_actor_loss),
      LESSON_COLUMN(S, low_critic_loss),  LESSON_COLUMN(S, low_q),
      LESSON_COLUMN(S, low_updates),      LESSON_COLUMN(S, high_critic_loss),
      LESSON_COLUMN(S, high_policy_loss), LESSON_COLUMN(S, high_q),
      LESSON_COLUMN(S, high_updates),     LESSON_COLUMN(S, train_success),
      LESSON_COLUMN(S, final_distance),   LESSON_COLUMN(S, high_reward),
      LESSON_COLUMN(S, subgoal_distance), LESSON_COLUMN(S, coverage),
      LESSON_COLUMN(S, subgoal_reach),    LESSON_COLUMN(S, subgoal_progress),
      LESSON_COLUMN(S, delta_norm),       LESSON_COLUMN(S, phi_norm),
      LESSON_COLUMN(S, phi_step),         LESSON_COLUMN(S, intrinsic_reward)};
  return t;
}

const std::vector<Column<hrl::EvalStats>>& eval_table() {
  using S = hrl::EvalStats;
  static const std::vector<Column<S>> t = {
      LESSON_COLUMN(S, episode),        LESSON_COLUMN(S, env_steps),
      LESSON_COLUMN(S, hard_success),   LESSON_COLUMN(S, random_success),
      LESSON_COLUMN(S, hard_final_distance), LESSON_COLUMN(S, random_final_distance)};
  return t;
}
#undef LESSON_COLUMN

template <class Stats>
std::vector<std::string> column_names(const std::vector<Column<Stats>>& table,
                                      std::initializer_list<const char*> wall) {
  std::vector<std::string> names;
  for (const auto& c : table) names.emplace_back(c.name);
  names.insert(names.end(), wall.begin(), wall.end());
  return names;
}

// One log row, in its table's order, then the wall-clock values.
template <class Stats>
std::vector<double> column_values(const std::vector<Column<Stats>>& table, const Stats& s,
                                  std::initializer_list<double> wall) {
  std::vector<double> values;
  for (const auto& c : table) values.push_back(c.value(s));
  values.insert(values.end(), wall.begin(), wall.end());
  return values;
}

}  // namespace

const std::vector<std::string>& progress_columns() {
  static const std::vector<std::string> c =
      column_names(progress_table(), {"wall_time_s", "wall_steps_per_s"});
  return c;
}

const std::vector<std::string>& eval_columns() {
  static const std::vector<std::string> c = column_names(eval_table(), {"wall_time_s"});
  return c;
}

namespace {

std::vector<std::string> as_row(const std::vector<double>& values) {
  std::vector<std::string> row;
  for (double v : values) row.push_back(io::fmt_num(v));
  return row;
}

// The same numbers as the CSV row, as TensorBoard scalars against env steps.
void log_scalars(io::EventWriter& events, const std::string& group, const std::vector<std::string>& columns,
                 const std::vector<double>& values, int64_t env_steps) {
  for (size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == "episode" || columns[i] == "env_steps" || std::isnan(values[i])) continue;
    events.add_scalar(group + "/" + columns[i], values[i], env_steps);
  }
  events.flush();
}

// Checkpoints are written beside training: the archive (a copy of the whole state at this
// point) is built on the training thread, then checksummed, written and fsynced on a thread of
// its own. The next checkpoint, and the end of the run, wait for the one in flight and rethrow
// its error (which names the file); until a write completes, latest.ckpt is the previous one.
class CheckpointWriter {
 public:
  ~CheckpointWriter() {
    if (pending_.valid()) pending_.wait();  // an error here was already reported, or is moot
  }
  // phi_snapshot: phi's weights alone (the phi.params entries) beside, for `lesson stability`.
  void write(hrl::Agent& agent, const RunFiles& files, bool keep_copy, bool phi_snapshot = false) {
    wait();
    auto ar = std::make_shared<io::Archive>();
    try {
      agent.save(*ar);
    } catch (const rl::NonFiniteState& e) {
      throw std::runtime_error(fmt::format(
          "the run's state went bad after episode {} (env step {}): {}; stopped without writing "
          "it, {} keeps the last good checkpoint",
          agent.episode() - 1, agent.env_steps(), e.what(), files.latest().string()));
    }
    fs::create_directories(files.checkpoints());
    const fs::path latest = files.latest();
    const fs::path copy =
        keep_copy ? files.checkpoints() / fmt::format("step-{:010d}.ckpt", agent.env_steps())
                  : fs::path();
    std::shared_ptr<io::Archive> phi;
    if (phi_snapshot) {
      phi = std::make_shared<io::Archive>();
      for (const std::string& key : ar->keys())
        if (key.starts_with("phi.params")) phi->put_raw(key, ar->raw(key).size()) = ar->raw(key);
    }
    const fs::path phi_path = phi ? files.phi_snapshot(agent.env_steps()) : fs::path();
    pending_ = std::async(std::launch::async, [ar, latest, copy, phi, phi_path] {
      pthread_setname_np(pthread_self(), "lesson-ckpt");  // visible in top, gdb and /proc
      ar->save(latest);
      if (!copy.empty()) ar->save(copy);
      if (phi && phi->keys().size() > 0) phi->save(phi_path);
    });
  }
  void wait() {
    if (pending_.valid()) pending_.get();
  }

 private:
  std::future<void> pending_;
};

void write_summary(const RunFiles& files, const hrl::TrainConfig& c, const TrainResult& r,
                   const std::string& method) {
  nlohmann::json j{{"env", c.run.env},
                   {"method", method},
                   {"seed", c.run.seed},
                   {"episodes", r.episodes},
                   {"env_steps", r.env_steps},
                   {"total_steps", c.run.total_steps},
                   {"finished", r.finished},
                   {"wall_seconds", r.wall_seconds},
                   {"lesson", fmt::format("{} ({})", version(), commit())}};
  j["last_hard_success"] = std::isnan(r.last_hard_success) ? nlohmann::json() : nlohmann::json(r.last_hard_success);
  j["best_hard_success"] = std::isnan(r.best_hard_success) ? nlohmann::json() : nlohmann::json(r.best_hard_success);
  io::write_file_atomic(files.summary(), j.dump(2) + "\n");
}

}  // namespace

bool load_checkpoint(hrl::Agent& agent, const fs::path& file) {
  const io::Archive archive = io::Archive::load(file);  // its errors name the file
  try {
    agent.load(archive);
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("checkpoint {} is unusable: {}", file.string(), e.what()));
  }
  return !archive.has(rl::StateIo::kExportKey);
}

std::unique_ptr<hrl::Agent> load_run(const fs::path& dir, const fs::path& checkpoint) {
  const RunFiles files{dir};
  if (!fs::exists(files.config()))
    throw std::runtime_error(fmt::format("{} is not a run directory (no config.toml)", dir.string()));
  auto agent = make_agent(config_from_toml_file(files.config()));
  if (!checkpoint.empty()) {
    if (!fs::exists(checkpoint))
      throw std::runtime_error(fmt::format("checkpoint {} does not exist", checkpoint.string()));
    load_checkpoint(*agent, checkpoint);
    return agent;
  }
  if (!fs::exists(files.latest()))
    throw std::runtime_error(fmt::format("{}: no checkpoint yet ({} is missing)", dir.string(),
                                         files.latest().string()));
  load_checkpoint(*agent, files.latest());
  return agent;
}

ExportResult export_run(const fs::path& dir, const fs::path& out, const fs::path& checkpoint) {
  if (fs::exists(out)) throw std::runtime_error(fmt::format("export: {} already exists", out.string()));
  const RunFiles from{dir}, to{out};
  const fs::path file = checkpoint.empty() ? from.latest() : checkpoint;
  std::unique_ptr<hrl::Agent> agent = load_run(dir, checkpoint);
  io::Archive ar;
  agent->save(ar, /*for_export=*/true);
  // Into a temporary sibling renamed at the end, so that `out` is either absent or complete.
  const fs::path tmp = out.parent_path() / (out.filename().string() + ".tmp-export");
  fs::remove_all(tmp);
  const RunFiles staged{tmp};
  fs::create_directories(staged.checkpoints());
  for (const auto& [src, dst] : {std::pair{from.config(), staged.config()}, {from.eval(), staged.eval()},
                                 {from.progress(), staged.progress()}, {from.summary(), staged.summary()}})
    if (fs::exists(src)) io::write_file_atomic(dst, io::read_file(src));
  ar.save(staged.latest());
  fs::rename(tmp, out);
  return {agent->env_steps(), fs::file_size(file), fs::file_size(to.latest())};
}

std::unique_ptr<hrl::Trainer> load_hierarchical_run(const fs::path& dir, const std::string& what) {
  std::unique_ptr<hrl::Agent> agent = load_run(dir);
  if (auto* t = dynamic_cast<hrl::Trainer*>(agent.get())) {
    agent.release();
    return std::unique_ptr<hrl::Trainer>(t);
  }
  throw std::runtime_error(fmt::format("{} needs a hierarchical run; {} is a run of method '{}', "
                                       "which has no subgoal space",
                                       what, dir.string(), agent->method()));
}

TrainResult train_run(hrl::TrainConfig config, const TrainOptions& o) {
  const RunFiles files{o.out};
  // From here a signal stops the run at an episode boundary. First, so that the math libraries'
  // thread pools, started below, block the stop signals too (guard.h).
  const StopSignals stop_signals;
  configure_threads(config.run.threads);
  std::unique_ptr<hrl::Agent> agent;
  std::optional<RunLock> lock;
  TrainResult result;
  double wall_before = 0;  // seconds this run trained in earlier processes
  if (o.resume) {
    if (!fs::exists(files.config()))
      throw std::runtime_error(fmt::format("{} is not a run directory (no config.toml)", o.out.string()));
    check_run_files(files);
    lock.emplace(files.lock());
    remove_stale_temporaries(files);
    config = config_from_toml_file(files.config());
    // A new total (--steps) is the run's from now on: config.toml records it once the checkpoint
    // has loaded, so that a later plain --resume goes on to it rather than stopping at the old one.
    const bool new_total = o.total_steps && *o.total_steps != config.run.total_steps;
    if (o.total_steps) config.run.total_steps = *o.total_steps;
    const hrl::TrainConfig on_disk = config;  // without the --set of this process (kResumeKeys)
    if (!o.resume_sets.empty()) {
      for (const std::string& kv : o.resume_sets) {
        const std::string key = kv.substr(0, kv.find('='));
        if (std::find(std::begin(kResumeKeys), std::end(kResumeKeys), key) == std::end(kResumeKeys))
          throw ConfigError(fmt::format(
              "--resume continues a run as configured; '{}' would change what it computes (a resumed run "
              "takes --set only for {})",
              key, fmt::join(kResumeKeys, ", ")));
      }
      OptionBinder binder;
      bind_config(config, binder);
      binder.apply(o.resume_sets);  // this process only: config.toml keeps the run's own values
    }
    check_memory(config, envs::make_env(config.run.env, config.env)->spec());
    agent = make_agent(config);
    if (fs::exists(files.latest()) && !load_checkpoint(*agent, files.latest()))
      throw std::runtime_error(fmt::format(
          "{} is an export (lesson export): its checkpoint holds no replay buffers, optimizer moments or target "
          "networks, so training cannot go on from it as the run would have; resume the run it was exported "
          "from, or start a new one with --init-from {}",
          o.out.string(), o.out.string()));
    if (new_total) {
      hrl::TrainConfig written = on_disk;
      io::write_file_atomic(files.config(), config_to_toml(written));
    }
    // Rows past the checkpoint are redone: drop them so the CSVs match an uninterrupted run,
    // and the TensorBoard scalars past it too, so that no step is shown twice. Every file is
    // read and checked (its header, each row's fields) before any is rewritten, so that a damaged
    // one stops the resume with the others as they were.
    // A finished run extended to a new total also loses its closing evaluation's row (off the
    // interval; see the loop below), which a run trained to that total would not have.
    const long episodes = agent->episode();
    const bool extended = !agent->finished();
    std::vector<std::pair<fs::path, std::string>> rewrites;
    for (const auto& [csv, columns] : {std::pair{files.progress(), &progress_columns()}, {files.eval(), &eval_columns()}})
      if (fs::exists(csv)) {
        io::check_csv_header(csv, *columns);
        const bool eval_log = csv == files.eval();
        rewrites.emplace_back(csv, io::truncated_csv(csv, [&](const std::vector<std::string>& row) {
          const long e = io::parse_integer(row[0], fmt::format("{} column 'episode'", csv.string()));
          const bool on_interval = e > 0 && e % config.eval.interval == 0;
          return e < episodes && (!eval_log || !extended || on_interval);
        }));
      }
    for (const auto& [csv, text] : rewrites) io::write_file_atomic(csv, text);
    for (const fs::path& f : io::event_files(o.out)) io::truncate_events(f, agent->env_steps());
    // The wall clock goes on from the last row kept, so wall_time_s is the run's own time
    // across every process that trained it (the time lost after the checkpoint is not counted).
    if (fs::exists(files.progress())) {
      const io::CsvTable table(files.progress());
      if (table.rows() > 0) wall_before = table.number(table.rows() - 1, table.column("wall_time_s"));
    }
    if (fs::exists(files.eval())) {
      const io::CsvTable table(files.eval());
      const size_t hard = table.column("hard_success");
      for (size_t r = 0; r < table.rows(); ++r) {
        result.last_hard_success = table.number(r, hard);
        result.best_hard_success = std::isnan(result.best_hard_success)
                                       ? result.last_hard_success
                                       : std::max(result.best_hard_success, result.last_hard_success);
      }
    }
  } else {
    if (fs::exists(files.config()))
      throw std::runtime_error(fmt::format(
          "{} already holds a run; use --resume {} to continue it, or another --out",
          o.out.string(), o.out.string()));
    check_memory(config, envs::make_env(config.run.env, config.env)->spec());
    const bool made = !fs::exists(o.out);
    fs::create_directories(o.out);
    try {
      check_run_files(files);
      lock.emplace(files.lock());
      agent = make_agent(config);
      if (o.init_from) agent->load_transfer(io::Archive::load(RunFiles{*o.init_from}.latest()));
      io::write_file_atomic(files.config(), config_to_toml(config));
    } catch (...) {
      // A run that never started leaves no half-made directory: its lock, then the directory
      // itself where this call made it and it is empty.
      if (lock) {
        lock.reset();
        std::error_code ec;
        fs::remove(files.lock(), ec);
        if (made) fs::remove(o.out, ec);
      }
      throw;
    }
  }
  if (o.progress && agent->config().run.learner_threads != 1) {
    const auto lt = concurrency::resolve_learner_threads(agent->config().run.learner_threads);
    fmt::print(stderr, "learner threads: {} ({})\n", lt.threads, lt.reason);
  }
  const bool resume_csv = o.resume;
  io::CsvWriter progress(files.progress(), progress_columns(), resume_csv);
  io::CsvWriter eval(files.eval(), eval_columns(), resume_csv);
  io::ProgressLine line;
  io::EventWriter events(o.out);

  CheckpointWriter checkpoints;
  const auto t0 = Clock::now();
  const long steps_at_start = agent->env_steps();
  long episodes_this_call = 0;
  auto this_process = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto wall = [&] { return wall_before + this_process(); };
  while (!agent->finished()) {
    const hrl::EpisodeStats s = agent->train_episode();
    check_finite(s);
    const double w = wall();
    const double rate = (agent->env_steps() - steps_at_start) / std::max(this_process(), 1e-9);
    const std::vector<double> values = column_values(progress_table(), s, {w, rate});
    progress.row(as_row(values));
    log_scalars(events, "train", progress_columns(), values, s.env_steps);
    // Evaluate every eval.interval episodes and once more at the end, so a run's last eval.csv
    // row is its final result (algorithm.md 2.8 evaluates only on the interval).
    bool checkpointed = false;
    if (agent->evaluation_due() || agent->finished()) {
      // The closing evaluation of a run that ends off the interval is checkpointed before it
      // runs: evaluating draws from the environments' generators (the random-goal rollouts run
      // on the training env, as in the reference), so a run extended from that checkpoint goes
      // on exactly as one trained to the new total from the start (its extra eval.csv row is
      // dropped at the resume).
      const bool closing = !agent->evaluation_due();
      if (closing) {
        checkpoints.write(*agent, files, config.eval.keep_all_checkpoints, config.eval.phi_snapshots);
        checkpointed = true;
      }
      {
        const hrl::EvalStats e = agent->evaluate();
        const std::vector<double> ev = column_values(eval_table(), e, {wall()});
        eval.row(as_row(ev));
        log_scalars(events, "eval", eval_columns(), ev, e.env_steps);
        result.last_hard_success = e.hard_success;
        result.best_hard_success = std::isnan(result.best_hard_success)
                                       ? e.hard_success
                                       : std::max(result.best_hard_success, e.hard_success);
      }
      if (!closing) {
        checkpoints.write(*agent, files, config.eval.keep_all_checkpoints, config.eval.phi_snapshots);
        checkpointed = true;
      }
    }
    if (const int sig = StopSignals::received(); sig != 0 && !agent->finished()) {
      // Stopped at this episode boundary: the checkpoint is this point exactly, so a resume
      // continues as the uninterrupted run would (no evaluation is added here).
      if (!checkpointed) checkpoints.write(*agent, files, /*keep_copy=*/false);
      result.stopped_by = sig;
      break;
    }
    if (o.progress)
      line.update(agent->env_steps(), agent->config().run.total_steps, rate, result.last_hard_success);
    if (o.stop_after_episodes >= 0 && ++episodes_this_call >= o.stop_after_episodes) break;
  }
  checkpoints.wait();
  if (o.progress) line.finish();
  result.episodes = agent->episode();
  result.env_steps = agent->env_steps();
  result.wall_seconds = wall();
  result.finished = agent->finished();
  write_summary(files, config, result, agent->method());
  return result;
}

}  // namespace lesson::exp
