#include "lesson/exp/sweep.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "lesson/exp/guard.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/util/options.h"

extern char** environ;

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

namespace {

struct Job {
  std::string name;
  fs::path dir;
  std::vector<std::string> args;
  pid_t pid = -1;
};

bool finished(const fs::path& dir) {
  const fs::path summary = dir / "summary.json";
  if (!fs::exists(summary)) return false;
  try {
    return nlohmann::json::parse(io::read_file(summary)).value("finished", false);
  } catch (const std::exception&) {
    return false;
  }
}

// "steps 12000" from the run's last progress row, or "starting".
std::string run_status(const fs::path& dir) {
  const fs::path p = dir / "progress.csv";
  if (!fs::exists(p)) return "starting";
  const io::CsvTable table(p);
  if (table.rows() == 0) return "starting";
  return fmt::format("{} steps", table.text(table.rows() - 1, table.column("env_steps")));
}

pid_t spawn(const fs::path& binary, const std::vector<std::string>& args, const fs::path& log) {
  std::vector<char*> argv;
  std::string bin = binary.string();
  argv.push_back(bin.data());
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  // Each run in a process group of its own: a Ctrl-C at the terminal reaches the sweep only,
  // which passes it on once (a run that got it twice would stop at once, not gracefully).
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, bin.c_str(), &actions, &attr, argv.data(), environ);
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error(fmt::format("could not start {}: {}", bin, std::strerror(rc)));
  return pid;
}

}  // namespace

SweepResult run_sweep(const SweepOptions& o) {
  if (o.methods.empty()) throw ConfigError("--methods: give at least one method");
  fs::create_directories(o.out);
  int jobs = o.jobs > 0 ? o.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  // No more at a time than there are runs: a sweep of one run keeps both learner threads.
  jobs = std::max(1, std::min(jobs, static_cast<int>(o.methods.size() * o.seeds.size())));
  std::vector<Job> pending;
  SweepResult result;
  for (const auto& m : o.methods)
    for (unsigned long s : o.seeds) {
      Job j;
      j.name = fmt::format("{}{}-s{}", m, o.variant == "paper" ? "-paper" : "", s);
      j.dir = o.out / j.name;
      ++result.runs;
      if (finished(j.dir)) {
        ++result.skipped;
        continue;
      }
      if (fs::exists(j.dir / "config.toml")) {
        j.args = {"train", "--resume", j.dir.string(), "--quiet"};
        if (o.steps > 0) j.args.insert(j.args.end(), {"--steps", std::to_string(o.steps)});
      } else {
        j.args = {"train", "--preset", o.preset, "--method", m, "--variant", o.variant,
                  "--seed", std::to_string(s), "--out", j.dir.string(), "--quiet"};
        if (o.steps > 0) j.args.insert(j.args.end(), {"--steps", std::to_string(o.steps)});
        // Several runs at a time share the cores: one learner thread each (same results).
        if (jobs > 1) j.args.insert(j.args.end(), {"--set", "run.learner_threads=1"});
        for (const auto& kv : o.sets) j.args.insert(j.args.end(), {"--set", kv});
      }
      pending.push_back(std::move(j));
    }
  fmt::print("sweep {}: {} runs ({} already finished), {} at a time, in {}\n", o.preset,
             result.runs, result.skipped, jobs, o.out.string());
  std::fflush(stdout);

  const StopSignals stop_signals;  // forwarded to the runs, which stop with a checkpoint
  int stopping = 0, stopped = 0;
  std::vector<Job> running;
  size_t next = 0;
  int done = result.skipped;
  auto last_report = std::chrono::steady_clock::now();
  while ((next < pending.size() && !stopping) || !running.empty()) {
    if (const int sig = StopSignals::received(); sig != 0 && !stopping) {
      stopping = sig;
      fmt::print("  {}: stopping {} running runs at their next episode end\n", signal_name(sig),
                 running.size());
      std::fflush(stdout);
      for (const auto& j : running) kill(j.pid, sig);
    }
    while (!stopping && next < pending.size() && static_cast<int>(running.size()) < jobs) {
      Job j = pending[next++];
      j.pid = spawn(o.lesson_binary, j.args, o.out / (j.name + ".log"));
      running.push_back(std::move(j));
    }
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid > 0) {
      for (auto it = running.begin(); it != running.end(); ++it) {
        if (it->pid != pid) continue;
        const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
        if (WIFEXITED(status) && WEXITSTATUS(status) == kExitStopped) {
          ++stopped;
          fmt::print("  stopped  {} (resumable)\n", it->name);
          running.erase(it);
          break;
        }
        ++done;
        if (!ok) ++result.failed;
        fmt::print("  {} {} ({}/{})\n", ok ? "finished" : "FAILED  ", it->name, done, result.runs);
        if (!ok) fmt::print("    see {}\n", (o.out / (it->name + ".log")).string());
        running.erase(it);
        break;
      }
      std::fflush(stdout);
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_report).count() >= o.report_seconds && !running.empty()) {
      last_report = now;
      std::string line = fmt::format("  {}/{} done; running:", done, result.runs);
      for (const auto& j : running) line += fmt::format(" {} ({})", j.name, run_status(j.dir));
      fmt::print("{}\n", line);
      std::fflush(stdout);
    }
  }
  if (stopping)
    throw StoppedBySignal(stopping, fmt::format(
        "sweep stopped by {}: {} runs stopped with a checkpoint, {} not started; the same "
        "command continues it",
        signal_name(stopping), stopped, pending.size() - next));
  return result;
}

}  // namespace lesson::exp
