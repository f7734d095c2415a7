// A sweep on Slurm: the array script (each task trains or resumes one run), its submission,
// and the job states that sacct and squeue report.
#include "lesson/exp/sweep.h"
#include "lesson/exp/sweep_plan.h"

#include <fmt/format.h>
#include <sys/wait.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>

#include "lesson/exp/guard.h"
#include "lesson/exp/process.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/toml_config.h"
#include "lesson/util/options.h"

namespace lesson::exp {
namespace fs = std::filesystem;
using namespace sweep_detail;

namespace {

std::string shell_words(const std::vector<std::string>& words) {
  std::string out;
  for (const auto& w : words) out += (out.empty() ? "" : " ") + shell_quote(w);
  return out;
}

}  // namespace

long slurm_time_seconds(const std::string& time) {
  // [D-]HH[:MM[:SS]] with a day, else MM[:SS] or HH:MM:SS, as sbatch reads --time.
  auto bad = [&]() -> long {
    throw ConfigError(fmt::format("--time '{}' is not a Slurm time limit (MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or "
                                  "D-HH:MM:SS)", time));
  };
  std::string rest = time;
  long days = 0;
  if (const size_t dash = rest.find('-'); dash != std::string::npos) {
    try {
      days = std::stol(rest.substr(0, dash));
    } catch (const std::exception&) {
      return bad();
    }
    rest = rest.substr(dash + 1);
  }
  std::vector<long> parts;
  for (size_t start = 0; start <= rest.size();) {
    const size_t colon = std::min(rest.find(':', start), rest.size());
    const std::string p = rest.substr(start, colon - start);
    if (p.empty() || p.find_first_not_of("0123456789") != std::string::npos || parts.size() == 3) return bad();
    parts.push_back(std::stol(p));
    start = colon + 1;
  }
  if (time.find('-') != std::string::npos) {  // D-HH, D-HH:MM, D-HH:MM:SS
    while (parts.size() < 3) parts.push_back(0);
    return days * 86400 + parts[0] * 3600 + parts[1] * 60 + parts[2];
  }
  if (parts.size() == 1) return parts[0] * 60;                    // MM
  if (parts.size() == 2) return parts[0] * 60 + parts[1];         // MM:SS
  return parts[0] * 3600 + parts[1] * 60 + parts[2];              // HH:MM:SS
}

namespace {

// The Slurm states in which a task still holds, or will hold, its run.
bool slurm_active(const std::string& state) {
  static const char* active[] = {"PENDING", "RUNNING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "CONFIGURING",
                                 "COMPLETING", "SUSPENDED", "RESIZING", "STAGE_OUT", "SIGNALING"};
  return std::find(std::begin(active), std::end(active), state) != std::end(active);
}

}  // namespace

std::string slurm_array_script(const SweepOptions& o, const SlurmOptions& slurm,
                               SweepResult& result, std::vector<std::string>* tasks,
                               const std::set<std::string>& leave_out) {
  if (planned_runs(o).empty()) throw ConfigError("--methods: give at least one method");
  if (!slurm.time.empty() && slurm_time_seconds(slurm.time) <= slurm.signal_seconds)
    throw ConfigError(fmt::format(
        "--time {} ({} s) is not longer than the warning that stops a task ahead of its limit ({} s): every task "
        "would be told to stop as it starts; give a longer --time",
        slurm.time, slurm_time_seconds(slurm.time), slurm.signal_seconds));
  std::vector<Job> jobs = plan(o, slurm.cpus_per_task == 1, result);
  std::erase_if(jobs, [&](const Job& j) {
    if (!leave_out.count(j.run.name)) return false;
    ++result.queued;
    return true;
  });
  if (tasks)
    for (const Job& j : jobs) tasks->push_back(j.run.name);
  std::string s = "#!/bin/bash\n";
  s += fmt::format("#SBATCH --job-name={}\n", shell_quote("lesson-" + (o.runs.empty() ? fs::path(o.preset).stem().string() : o.plan_name)));
  if (!jobs.empty())
    s += fmt::format("#SBATCH --array=0-{}{}\n", jobs.size() - 1,
                     slurm.throttle > 0 ? fmt::format("%{}", slurm.throttle) : "");
  s += fmt::format("#SBATCH --cpus-per-task={}\n", slurm.cpus_per_task);
  auto option = [&](const char* name, const std::string& value) {
    if (!value.empty()) s += fmt::format("#SBATCH --{}={}\n", name, value);
  };
  option("partition", slurm.partition);
  option("time", slurm.time);
  option("mem", slurm.mem);
  option("account", slurm.account);
  option("qos", slurm.qos);
  option("gres", slurm.gres);
  for (const auto& a : slurm.sbatch_args) s += fmt::format("#SBATCH {}\n", a);
  // Slurm's own log of each task (its shell's messages); the run's output goes to a log named
  // by the run, since the array index is not the seed.
  s += fmt::format("#SBATCH --output={}\n", (fs::absolute(o.out) / "slurm-%A_%a.log").string());
  s += "#SBATCH --open-mode=append\n#SBATCH --requeue\n";
  s += fmt::format("#SBATCH --signal=B:USR1@{}\n", slurm.signal_seconds);
  s += fmt::format("# {} runs, {} finished, {} still queued or running; written by `lesson sweep --backend slurm`.\n",
                   result.runs, result.skipped, result.queued);
  s += fmt::format("lesson={}\n", shell_quote(o.lesson_binary.string()));
  s += "case \"${SLURM_ARRAY_TASK_ID:-0}\" in\n";
  for (size_t i = 0; i < jobs.size(); ++i)
    s += fmt::format("  {}) run={}; fresh=({}); more=({}) ;;\n", i, shell_quote(fs::absolute(jobs[i].dir).string()),
                     shell_words(jobs[i].fresh),
                     shell_words(jobs[i].more));
  s += "  *) echo \"no run for task $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n";
  s += "echo \"task ${SLURM_ARRAY_JOB_ID:-}_${SLURM_ARRAY_TASK_ID:-0} on $(hostname): $run\"\n";
  s += "mkdir -p \"$(dirname \"$run\")\"\nexec >> \"$run.log\" 2>&1  # the run's own log, as a local sweep names it\n";
  s += "if [ -f \"$run/config.toml\" ]; then args=(train --resume \"$run\" \"${more[@]}\"); "
       "else args=(\"${fresh[@]}\"); fi\n";
  s += "\"$lesson\" \"${args[@]}\" &\npid=$!\n"
       "trap 'kill -USR1 $pid 2>/dev/null' USR1 TERM\n"
       "wait $pid; rc=$?\n"
       "while kill -0 $pid 2>/dev/null; do wait $pid; rc=$?; done  # a trapped signal ends wait early\n"
       "if [ \"$rc\" -eq 75 ] && [ -n \"${SLURM_ARRAY_JOB_ID:-}\" ]; then\n"
       "  scontrol requeue \"${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"  # stopped with a checkpoint\n"
       "fi\nexit $rc\n";
  return s;
}

SweepResult submit_slurm(const SweepOptions& o, const SlurmOptions& slurm) {
  SweepResult result;
  std::vector<std::string> tasks;
  // Runs whose task of an earlier submission is still queued or running, or that a process
  // trains now, are left to it: a second task on the same run would take turns with the first.
  std::set<std::string> busy;
  if (fs::exists(o.out)) {
    for (const auto& [run, state] : slurm_run_states(o.out))
      if (slurm_active(state)) busy.insert(run);
    for (const PlannedRun& r : planned_runs(o))
      if (run_lock_held(o.out / r.name / "train.lock")) busy.insert(r.name);
  }
  const std::string script = slurm_array_script(o, slurm, result, &tasks, busy);
  const int n = static_cast<int>(tasks.size());
  if (n == 0) {
    fmt::print("nothing to do: of {} runs, {} are finished and {} still queued or running{}\n", result.runs,
               result.skipped, result.queued, result.queued ? " (lesson sweep --status shows them)" : "");
    return result;
  }
  fs::create_directories(o.out);
  const fs::path file = o.out / "sweep.sbatch";
  io::write_file_atomic(file, script);
  auto mapping = [&] {
    std::string m;
    for (int i = 0; i < n; ++i) m += fmt::format("  task {} -> {}\n", i, tasks[i]);
    return m;
  };
  if (slurm.dry_run) {
    fmt::print("{}", script);
    fmt::print("# wrote {} ({} tasks); not submitted (--dry-run), sweep.json untouched\n{}", file.string(), n,
               mapping());
    return result;
  }
  write_manifest(o);
  const fs::path log = o.out / "sbatch.log";
  io::write_file_atomic(log, "");
  std::vector<std::string> args = {file.string()};
  const pid_t pid = spawn("sbatch", args, log);
  int status = 0;
  waitpid(pid, &status, 0);
  const std::string said = io::read_file(log);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(fmt::format("sbatch {} failed: {}", file.string(), said));
  // "Submitted batch job 1234" (possibly "... on cluster c"): the job id for --status.
  const std::string marker = "Submitted batch job ";
  if (const size_t at = said.find(marker); at != std::string::npos) {
    const size_t begin = at + marker.size();
    const size_t end = said.find_first_not_of("0123456789", begin);
    const std::string job = said.substr(begin, end - begin);
    if (!job.empty()) {
      nlohmann::json jobs = recorded_jobs(o.out);
      jobs.push_back({{"job", job}, {"tasks", tasks}});
      write_manifest(o, jobs);
    }
  }
  fmt::print("{}{} tasks submitted from {}{}:\n{}", said, n, file.string(),
             result.queued ? fmt::format(" ({} runs left to the tasks still queued or running)", result.queued) : "",
             mapping());
  return result;
}

namespace {


// The output of a Slurm query command, or nullopt where it cannot run (no Slurm here) or fails.
std::optional<std::string> query(const std::string& command, const std::vector<std::string>& args,
                                 const fs::path& scratch) {
  try {
    io::write_file_atomic(scratch, "");
    const pid_t pid = spawn(command, args, scratch);
    int status = 0;
    waitpid(pid, &status, 0);
    std::string out = io::read_file(scratch);
    fs::remove(scratch);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return std::nullopt;
    return out;
  } catch (const std::exception&) {
    std::error_code ignored;
    fs::remove(scratch, ignored);
    return std::nullopt;
  }
}

// Array task index -> Slurm state: sacct's record of every task that started, then squeue's
// view of those still queued or running (fresher, so it wins).
std::map<int, std::string> slurm_states(const std::string& job, const fs::path& dir) {
  std::map<int, std::string> states;
  auto read = [&](const std::string& text, char sep) {
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
      const size_t cut = line.find(sep);
      if (cut == std::string::npos) continue;
      std::string id = line.substr(0, cut), state = line.substr(cut + 1);
      state = state.substr(0, state.find_first_of(" \t|"));  // "CANCELLED by 0" -> CANCELLED
      const std::string prefix = job + "_";
      if (!id.starts_with(prefix)) continue;  // the job's steps (1234_0.batch) are not tasks
      id = id.substr(prefix.size());
      if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos) continue;
      states[std::stoi(id)] = state;
    }
  };
  if (auto acct = query("sacct", {"-n", "-P", "-X", "-j", job, "-o", "JobID,State"}, dir / ".sacct.out"))
    read(*acct, '|');
  if (auto queue = query("squeue", {"-h", "-r", "-j", job, "-o", "%i %T"}, dir / ".squeue.out"))
    read(*queue, ' ');
  return states;
}

}  // namespace

std::map<std::string, std::string> sweep_detail::slurm_run_states(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& j : recorded_jobs(dir)) {
    const auto& tasks = j.at("tasks");
    for (const auto& [task, state] : slurm_states(j.at("job").get<std::string>(), dir))
      if (task >= 0 && static_cast<size_t>(task) < tasks.size()) out[tasks.at(task).get<std::string>()] = state;
  }
  return out;
}

}  // namespace lesson::exp
