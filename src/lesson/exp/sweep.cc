#include "lesson/exp/sweep.h"
#include "lesson/exp/sweep_plan.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstring>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "lesson/exp/guard.h"
#include "lesson/exp/process.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/progress.h"
#include "lesson/io/toml_config.h"
#include "lesson/util/options.h"

namespace lesson::exp {
namespace fs = std::filesystem;

std::vector<unsigned long> parse_seed_list(const std::string& text) {
  std::vector<unsigned long> seeds;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    const std::string item = text.substr(start, end - start);
    try {
      size_t used = 0;
      const size_t dash = item.find('-');
      if (dash == std::string::npos) {
        seeds.push_back(std::stoul(item, &used));
        if (used != item.size()) throw std::invalid_argument(item);
      } else {
        const unsigned long lo = std::stoul(item.substr(0, dash)), hi = std::stoul(item.substr(dash + 1));
        if (hi < lo) throw std::invalid_argument(item);
        for (unsigned long s = lo; s <= hi; ++s) seeds.push_back(s);
      }
    } catch (const std::exception&) {
      throw ConfigError(fmt::format("--seeds: '{}' is not a seed, a range a-b, or a list of them", text));
    }
    start = end + 1;
  }
  if (seeds.empty()) throw ConfigError("--seeds: no seeds given");
  return seeds;
}


namespace sweep_detail {

bool finished(const fs::path& dir) {
  const nlohmann::json s = io::read_json_object(dir / "summary.json");
  if (!s.contains("finished") || s.at("finished") != true) return false;  // null (no object) contains nothing
  // An extension rewrites config.toml's total before it trains, and summary.json only at its
  // end: a summary of fewer steps than the config asks is an earlier finish, not this one.
  if (s.contains("total_steps") && s.at("total_steps").is_number_integer())
    return s.at("total_steps").get<long>() >= total_steps(dir / "config.toml");
  return true;
}

long total_steps(const fs::path& config) {
  try {
    for (const auto& [key, value] : io::flatten_toml_file(config))
      if (key == "run.total_steps") return std::stol(value);
  } catch (const std::exception&) {
  }
  return 0;
}

// "12000/50000 steps, 231 steps/s, ETA 3m 10s" from the run's last progress row, or "starting".
std::string run_status(const fs::path& dir) {
  const fs::path p = dir / "progress.csv";
  if (!fs::exists(p)) return "starting";
  const io::CsvTable table(p);
  if (table.rows() == 0) return "starting";
  const size_t last = table.rows() - 1;
  const double steps = table.number(last, table.column("env_steps"));
  const double rate = table.number(last, table.column("wall_steps_per_s"));
  const long total = total_steps(dir / "config.toml");
  if (total <= 0 || !(rate > 0)) return fmt::format("{:.0f} steps", steps);
  return fmt::format("{:.0f}/{} steps, {:.0f} steps/s, ETA {}", steps, total, rate,
                     io::format_eta(std::max(0.0, total - steps) / rate));
}

bool done(const fs::path& dir, const PlannedRun& run) {
  return finished(dir) && (run.steps <= 0 || total_steps(dir / "config.toml") >= run.steps);
}

// The arguments that start a run afresh, and those that continue it.
std::vector<std::string> fresh_args(const SweepOptions& o, const PlannedRun& run, const fs::path& dir,
                                    bool one_learner_thread) {
  std::vector<std::string> a = {"train", "--preset", run.preset};
  if (!run.method.empty()) a.insert(a.end(), {"--method", run.method});
  a.insert(a.end(), {"--variant", run.variant});
  if (run.seed) a.insert(a.end(), {"--seed", std::to_string(*run.seed)});
  a.insert(a.end(), {"--out", dir.string(), "--quiet"});
  if (run.steps > 0) a.insert(a.end(), {"--steps", std::to_string(run.steps)});
  if (!run.init_from.empty()) a.insert(a.end(), {"--init-from", run.init_from});
  // Several runs sharing the cores: one learner thread each (same results).
  if (one_learner_thread) a.insert(a.end(), {"--set", "run.learner_threads=1"});
  for (const auto& kv : run.sets) a.insert(a.end(), {"--set", kv});
  for (const auto& kv : o.sets) a.insert(a.end(), {"--set", kv});
  return a;
}

std::vector<std::string> resume_options(const PlannedRun& run, bool one_learner_thread) {
  std::vector<std::string> a = {"--quiet"};
  if (run.steps > 0) a.insert(a.end(), {"--steps", std::to_string(run.steps)});
  // A run started alone (or elsewhere) shares the cores now (same results on one thread or two).
  if (one_learner_thread) a.insert(a.end(), {"--set", "run.learner_threads=1"});
  return a;
}

std::vector<std::string> resume_args(const Job& job) {
  std::vector<std::string> a = {"train", "--resume", job.dir.string()};
  a.insert(a.end(), job.more.begin(), job.more.end());
  return a;
}

// The Slurm jobs a sweep directory's manifest records, oldest first: [{"job": id, "tasks": [run
// of each array task]}]. Manifests of lessons before resubmissions were tracked hold one job
// as {"job", "tasks"}.
nlohmann::json recorded_jobs(const fs::path& dir) {
  const fs::path manifest = dir / "sweep.json";
  if (!fs::exists(manifest)) return nlohmann::json::array();
  try {
    const nlohmann::json j = nlohmann::json::parse(io::read_file(manifest));
    if (!j.contains("slurm")) return nlohmann::json::array();
    const auto& s = j.at("slurm");
    if (s.contains("jobs")) return s.at("jobs");
    return nlohmann::json::array({{{"job", s.at("job")}, {"tasks", s.at("tasks")}}});
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{} is not a sweep manifest: {}", manifest.string(), e.what()));
  }
}

// DIR/sweep.json: the sweep's runs, for --status (rewritten by each start of the sweep), and
// the Slurm jobs submitted for it with the run of each array task (`jobs`; null: as recorded).
void write_manifest(const SweepOptions& o, const nlohmann::json& jobs) {
  nlohmann::json runs = nlohmann::json::array();
  for (const PlannedRun& r : planned_runs(o))
    runs.push_back({{"name", r.name}, {"preset", r.preset}, {"method", r.method}, {"variant", r.variant},
                    {"seed", r.seed ? nlohmann::json(*r.seed) : nlohmann::json()}});
  nlohmann::json j{{"runs", runs}};
  if (o.runs.empty()) j.update({{"preset", o.preset}, {"variant", o.variant}});
  else j["plan"] = o.plan_name;
  const nlohmann::json slurm_jobs = jobs.is_null() ? recorded_jobs(o.out) : jobs;
  if (!slurm_jobs.empty()) j["slurm"] = {{"jobs", slurm_jobs}};
  io::write_file_atomic(o.out / "sweep.json", j.dump(2) + "\n");
}

// Every planned run not yet done, with the arguments for its next start.
std::vector<Job> plan(const SweepOptions& o, bool one_learner_thread, SweepResult& result) {
  std::vector<Job> pending;
  for (const PlannedRun& r : planned_runs(o)) {
    Job j;
    j.run = r;
    j.dir = o.out / r.name;
    ++result.runs;
    if (done(j.dir, r)) {
      ++result.skipped;
      continue;
    }
    j.fresh = fresh_args(o, r, j.dir, one_learner_thread);
    j.more = resume_options(r, one_learner_thread);
    pending.push_back(std::move(j));
  }
  return pending;
}

}  // namespace sweep_detail

using namespace sweep_detail;

SweepResult run_sweep(const SweepOptions& o) {
  const size_t planned = planned_runs(o).size();
  if (planned == 0) throw ConfigError("--methods: give at least one method");
  fs::create_directories(o.out);
  int jobs = o.jobs > 0 ? o.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  // No more at a time than there are runs: a sweep of one run keeps both learner threads.
  jobs = std::max(1, std::min(jobs, static_cast<int>(planned)));
  SweepResult result;
  std::vector<Job> pending = plan(o, jobs > 1, result);
  write_manifest(o);
  fmt::print("sweep {}: {} runs ({} already finished), {} at a time, in {}\n", o.runs.empty() ? o.preset : o.plan_name,
             result.runs, result.skipped, jobs, o.out.string());
  std::fflush(stdout);

  const StopSignals stop_signals;  // forwarded to the runs, which stop with a checkpoint
  int stopping = 0, stopped = 0;
  std::vector<Job> running;
  size_t next = 0;
  int done_count = result.skipped;
  auto last_report = std::chrono::steady_clock::now();
  // Runs that another process is still training in (an earlier start of this sweep, say, whose
  // runs are stopping since it died, or runs started by hand): they hold cores, so they count
  // against --jobs, and they go on here once it lets go of them (unless that finished them).
  std::vector<Job> waiting;
  auto start = [&](Job j) {
    const auto args = fs::exists(j.dir / "config.toml") ? resume_args(j) : j.fresh;
    j.pid = spawn(o.lesson_binary, args, o.out / (j.run.name + ".log"), {.die_with_parent = true});
    running.push_back(std::move(j));
  };
  while (((next < pending.size() || !waiting.empty()) && !stopping) || !running.empty()) {
    if (const int sig = StopSignals::received(); sig != 0 && !stopping) {
      stopping = sig;
      fmt::print("  {}: stopping {} running runs at their next episode end\n", signal_name(sig),
                 running.size());
      std::fflush(stdout);
      for (const auto& j : running) kill(j.pid, sig);
    }
    for (auto it = waiting.begin(); !stopping && it != waiting.end() && static_cast<int>(running.size()) < jobs;) {
      if (run_lock_held(it->dir / "train.lock")) {
        ++it;
        continue;
      }
      if (done(it->dir, it->run)) {
        ++done_count;
        fmt::print("  finished {} (by the process that held it; {}/{})\n", it->run.name, done_count, result.runs);
        it = waiting.erase(it);
        continue;
      }
      fmt::print("  released {}: starting it\n", it->run.name);
      start(std::move(*it));
      it = waiting.erase(it);
    }
    while (!stopping && next < pending.size() && static_cast<int>(running.size() + waiting.size()) < jobs) {
      Job j = pending[next++];
      if (const auto holder = run_lock_holder(j.dir / "train.lock")) {
        fmt::print("  waiting  {}: still running (pid {}), started outside this sweep; it goes on here once that "
                   "process stops\n",
                   j.run.name, *holder);
        std::fflush(stdout);
        waiting.push_back(std::move(j));
        continue;
      }
      start(std::move(j));
    }
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid > 0) {
      for (auto it = running.begin(); it != running.end(); ++it) {
        if (it->pid != pid) continue;
        const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        if (WIFEXITED(status) && WEXITSTATUS(status) == kExitStopped) {
          ++stopped;
          fmt::print("  stopped  {} (resumable)\n", it->run.name);
          running.erase(it);
          break;
        }
        ++done_count;
        if (!ok) ++result.failed;
        fmt::print("  {} {} ({}/{})\n", ok ? "finished" : "FAILED  ", it->run.name, done_count, result.runs);
        if (!ok) fmt::print("    see {}\n", (o.out / (it->run.name + ".log")).string());
        running.erase(it);
        break;
      }
      std::fflush(stdout);
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_report).count() >= o.report_seconds &&
        (!running.empty() || !waiting.empty())) {
      last_report = now;
      // A line for the sweep, then one per running run with its rate and ETA.
      fmt::print("  {}/{} done, {} running, {} in another process, {} to start\n", done_count, result.runs,
                 running.size(), waiting.size(), pending.size() - next);
      for (const auto& j : running) fmt::print("    {}: {}\n", j.run.name, run_status(j.dir));
      for (const auto& j : waiting) fmt::print("    {} (another process's): {}\n", j.run.name, run_status(j.dir));
      std::fflush(stdout);
    }
  }
  if (stopping)
    throw StoppedBySignal(stopping, fmt::format(
        "sweep stopped by {}: {} runs stopped with a checkpoint, {} not started; the same "
        "command continues it",
        signal_name(stopping), stopped, pending.size() - next + waiting.size()));
  return result;
}

}  // namespace lesson::exp
