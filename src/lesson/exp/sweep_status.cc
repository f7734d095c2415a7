// `lesson sweep --status`: each run's state, steps and last success, read from its directory and,
// for a Slurm sweep, from its tasks' states.
#include "lesson/exp/sweep.h"
#include "lesson/exp/sweep_plan.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include "lesson/exp/guard.h"
#include "lesson/exp/process.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/toml_config.h"

namespace lesson::exp {
namespace fs = std::filesystem;
using namespace sweep_detail;

namespace {

// One run's line of the status, from its directory (what is unreadable stays unknown: the status
// shows what it can).
RunStatus read_run_status(const fs::path& sweep, const std::string& name) {
  RunStatus r;
  r.name = name;
  const fs::path dir = sweep / name;
  if (!fs::exists(dir / "config.toml")) {
    r.state = "pending";
    return r;
  }
  r.total_steps = total_steps(dir / "config.toml");
  if (fs::exists(dir / "progress.csv")) {
    const io::CsvTable progress(dir / "progress.csv");
    if (progress.rows() > 0)
      r.env_steps = static_cast<long>(progress.number(progress.rows() - 1, progress.column("env_steps")));
  }
  if (fs::exists(dir / "eval.csv")) {
    const io::CsvTable eval(dir / "eval.csv");
    if (eval.rows() > 0) r.last_hard_success = eval.number(eval.rows() - 1, eval.column("hard_success"));
  }
  if (run_lock_held(dir / "train.lock")) {
    r.state = "running";
  } else if (finished(dir)) {
    r.state = "finished";
  } else if (const std::string line = last_line(sweep / (name + ".log")); line.starts_with("error: ")) {
    r.state = "failed";
    r.detail = line;
  } else {
    r.state = "stopped";
    r.detail = "resumable: the same sweep command continues it";
  }
  return r;
}

}  // namespace

std::vector<RunStatus> sweep_status(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw std::runtime_error(fmt::format("{} is not a directory", dir.string()));
  std::vector<std::string> names;
  std::map<std::string, std::string> slurm;  // run name -> its task's Slurm state
  const fs::path manifest = dir / "sweep.json";
  if (fs::exists(manifest)) {
    try {
      const nlohmann::json j = nlohmann::json::parse(io::read_file(manifest));
      for (const auto& run : j.at("runs")) names.push_back(run.at("name").get<std::string>());
      slurm = slurm_run_states(dir);
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(fmt::format("{} is not a sweep manifest: {}", manifest.string(), e.what()));
    }
  } else {
    for (const auto& e : fs::directory_iterator(dir))
      if (fs::exists(e.path() / "config.toml")) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
  }
  if (names.empty())
    throw std::runtime_error(fmt::format("{} holds no sweep (no sweep.json and no run directories)", dir.string()));
  std::vector<RunStatus> out;
  for (const auto& n : names) {
    RunStatus r = read_run_status(dir, n);
    if (const auto it = slurm.find(n); it != slurm.end()) {
      r.slurm = it->second;
      if (r.slurm == "PENDING" && (r.state == "pending" || r.state == "stopped")) r.state = "queued";
    }
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace lesson::exp
