// The parts of a sweep that its local pool (sweep.cc), its Slurm submission (sweep_slurm.cc) and
// its status (sweep_status.cc) share: the planned runs with their arguments, the manifest
// (sweep.json) and what a run directory says of its state. Internal to exp/.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lesson/exp/sweep.h"

namespace lesson::exp::sweep_detail {

// One run of a sweep.
struct Job {
  PlannedRun run;
  std::filesystem::path dir;
  std::vector<std::string> fresh;   // to start it afresh
  std::vector<std::string> more;    // to continue it: the options after `train --resume DIR`
  pid_t pid = -1;
};

// Whether the run in dir finished (its summary.json says so, for the total its config.toml
// asks now).
bool finished(const std::filesystem::path& dir);
// run.total_steps of a run's config.toml (0 where unreadable).
long total_steps(const std::filesystem::path& config);
// A run's state in a word or two, for the sweep's progress lines.
std::string run_status(const std::filesystem::path& dir);
// Whether the run in dir is done with what the plan asks: finished, and (where the plan names
// its steps) to at least that many. A finished run given more steps is resumed to them.
bool done(const std::filesystem::path& dir, const PlannedRun& run);
// The `lesson train` arguments of a fresh run, and of its resume.
std::vector<std::string> fresh_args(const SweepOptions& o, const PlannedRun& run, const std::filesystem::path& dir,
                                    bool one_learner_thread);
// After `train --resume DIR`: its steps, and one learner thread where runs share the cores.
std::vector<std::string> resume_options(const PlannedRun& run, bool one_learner_thread);
std::vector<std::string> resume_args(const Job& job);
// The Slurm jobs that sweep.json records, and the manifest written (atomically) with them.
nlohmann::json recorded_jobs(const std::filesystem::path& dir);
void write_manifest(const SweepOptions& o, const nlohmann::json& jobs = nullptr);
// The sweep's runs, each fresh or resumed as its directory says; counts the finished ones in result.
std::vector<Job> plan(const SweepOptions& o, bool one_learner_thread, SweepResult& result);
// Run name -> the Slurm state of its latest task, over every job the manifest records (a later
// job's task wins: it was submitted for the run after the earlier one's ended).
std::map<std::string, std::string> slurm_run_states(const std::filesystem::path& dir);

}  // namespace lesson::exp::sweep_detail
