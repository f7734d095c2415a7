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
#include "lesson/exp/run_log.h"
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
  // A transferred run names its source.
  if (const auto t = io::read_json_object(files.transfer()); t.contains("init_from")) j["init_from"] = t["init_from"];
  j["last_hard_success"] = std::isnan(r.last_hard_success) ? nlohmann::json() : nlohmann::json(r.last_hard_success);
  j["best_hard_success"] = std::isnan(r.best_hard_success) ? nlohmann::json() : nlohmann::json(r.best_hard_success);
  io::write_file_atomic(files.summary(), j.dump(2) + "\n");
}

}  // namespace

namespace {

// The parts of train_run that differ between a new run and a resumed one.
struct Started {
  std::unique_ptr<hrl::Agent> agent;
  double wall_before = 0;  // seconds this run trained in earlier processes
  TrainResult result;      // the evaluations so far (a resumed run's best and last)
};

// --resume: the run as its config.toml has it (with --steps' new total and this process's --set of
// kResumeKeys), its agent from the latest checkpoint, and its CSVs and event files cut back to
// that checkpoint, so that they go on as an uninterrupted run's would.
Started resume_run(hrl::TrainConfig& config, const RunFiles& files, const TrainOptions& o, std::optional<RunLock>& lock) {
  Started started;
  std::unique_ptr<hrl::Agent>& agent = started.agent;
  double& wall_before = started.wall_before;
  TrainResult& result = started.result;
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
  // A finished run extended to a new total also takes its closing evaluation's row (off the
  // interval; see the loop below) out of eval.csv, which a run trained to that total would not
  // have; the row moves to closing-evals.csv.
  const long episodes = agent->episode();
  const bool extended = !agent->finished();
  std::vector<std::pair<fs::path, std::string>> rewrites;
  std::vector<std::vector<std::string>> closing;
  const std::vector<std::string> progress_header = progress_columns(*agent);
  for (const auto& [csv, columns] : {std::pair{files.progress(), &progress_header}, {files.eval(), &eval_columns()}})
    if (fs::exists(csv)) {
      const bool eval_log = csv == files.eval();
      auto keep = [&, csv = csv](const std::vector<std::string>& row) {
        const long e = io::parse_integer(row[0], fmt::format("{} column 'episode'", csv.string()));
        const bool on_interval = e > 0 && e % config.eval.interval == 0;
        if (e >= episodes) return false;  // redone after the checkpoint
        if (eval_log && extended && !on_interval) {
          closing.push_back(row);
          return false;
        }
        return true;
      };
      // A progress.csv from before the method's own columns existed gains them (NaN in its rows).
      if (std::optional<std::string> upgraded = eval_log ? std::nullopt : with_missing_columns(csv, *columns, keep)) {
        rewrites.emplace_back(csv, std::move(*upgraded));
        continue;
      }
      io::check_csv_header(csv, *columns);
      rewrites.emplace_back(csv, io::truncated_csv(csv, keep));
    }
  // Kept aside before eval.csv loses them; a row already there (from a resume that stopped
  // before eval.csv was rewritten) is not added twice.
  if (!closing.empty()) {
    std::set<std::string> there;
    if (fs::exists(files.closing_evals())) {
      const io::CsvTable kept(files.closing_evals());
      for (size_t r = 0; r < kept.rows(); ++r) there.insert(kept.text(r, 0));
    }
    io::CsvWriter aside(files.closing_evals(), eval_columns(), /*resume=*/true);
    for (const auto& row : closing)
      if (there.insert(row[0]).second) aside.row(row);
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
  return started;
}

// --init-from: phi and the low level from another run's latest checkpoint (or an export's), and
// transfer.json, which records where they came from: the source's directory, its checkpoint and
// what its summary.json says (env, method, seed, steps, binary). The run's summary names it too.
void transfer_into(hrl::Agent& agent, const RunFiles& files, const fs::path& source, bool progress) {
  const RunFiles from{source};
  nlohmann::json record{{"init_from", fs::absolute(source).lexically_normal().string()},
                        {"checkpoint", fs::absolute(from.latest()).lexically_normal().string()},
                        {"parts", "phi; the low level's actor and critic"}};
  auto text = [](const nlohmann::json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); };
  std::string about;  // ", a lesson run on ant-maze to 1500000 steps"
  const auto s = io::read_json_object(from.summary());
  for (const char* key : {"env", "method", "seed", "env_steps", "lesson"})
    if (s.contains(key)) record["source"][key] = s[key];
  if (s.contains("env") && s.contains("method") && s.contains("env_steps"))
    about = fmt::format(", a {} run on {} to {} steps", text(s["method"]), text(s["env"]), text(s["env_steps"]));
  try {
    agent.load_transfer(io::Archive::load(from.latest()));
  } catch (const std::exception& e) {
    throw ConfigError(fmt::format("--init-from {}{}: {}", source.string(), about, e.what()));
  }
  io::write_file_atomic(files.transfer(), record.dump(2) + "\n");
  if (progress) fmt::print(stderr, "phi and the low level from {}{}\n", source.string(), about);
}

// A new run: its directory, config.toml and agent (weights from --init-from); a run that never
// started leaves nothing behind.
Started start_run(hrl::TrainConfig& config, const RunFiles& files, const TrainOptions& o, std::optional<RunLock>& lock) {
  Started started;
  std::unique_ptr<hrl::Agent>& agent = started.agent;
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
    if (o.init_from) transfer_into(*agent, files, *o.init_from, o.progress);
    io::write_file_atomic(files.config(), config_to_toml(config));
  } catch (...) {
    // A run that never started leaves no half-made directory: its lock, then the directory
    // itself where this call made it and it is empty.
    if (lock) {
      lock.reset();
      std::error_code ec;
      fs::remove(files.lock(), ec);
      fs::remove(files.transfer(), ec);
      if (made) fs::remove(o.out, ec);
    }
    throw;
  }
  return started;
}

}  // namespace

TrainResult train_run(hrl::TrainConfig config, const TrainOptions& o) {
  const RunFiles files{o.out};
  // From here a signal stops the run at an episode boundary. First, so that the math libraries'
  // thread pools, started below, block the stop signals too (guard.h).
  const StopSignals stop_signals;
  configure_threads(config.run.threads);
  std::optional<RunLock> lock;
  Started started = o.resume ? resume_run(config, files, o, lock) : start_run(config, files, o, lock);
  std::unique_ptr<hrl::Agent> agent = std::move(started.agent);
  TrainResult result = started.result;
  const double wall_before = started.wall_before;
  if (o.progress && agent->config().run.learner_threads != 1) {
    const auto lt = concurrency::resolve_learner_threads(agent->config().run.learner_threads);
    fmt::print(stderr, "learner threads: {} ({})\n", lt.threads, lt.reason);
  }
  const bool resume_csv = o.resume;
  RunLog log(o.out, *agent, resume_csv);
  io::ProgressLine line;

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
    const io::Record& row = log.episode(s, w, rate);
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
        log.evaluation(e, wall());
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
      line.update(static_cast<long>(row.get("env_steps")), agent->config().run.total_steps,
                  row.get("wall_steps_per_s"), result.last_hard_success);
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
