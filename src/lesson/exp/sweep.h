// Many runs, each its own `lesson train` process, J at a time: every (method, seed) of one
// preset, or the runs a plan file lists (any presets, methods, seeds, steps and overrides).
// Resumable: finished runs are skipped, unfinished ones resumed. Each sweep lists its runs in
// DIR/sweep.json, which `lesson sweep --status DIR` reads.
#pragma once

#include <filesystem>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace lesson::exp {

// One run of a sweep: a directory name and what `lesson train` starts it with.
struct PlannedRun {
  std::string name;    // its directory under the sweep's
  std::string preset;
  std::string method;  // empty: the preset's own
  std::string variant = "reference";
  std::optional<unsigned long> seed;  // none: the preset's
  long steps = 0;                     // 0: the preset's
  std::vector<std::string> sets;  // key=value overrides, before the sweep's own --set
  std::string init_from;          // empty: none (else `--init-from`, for transfer)
};

struct SweepOptions {
  // Either the runs themselves (a plan file's), or preset x methods x seeds.
  std::vector<PlannedRun> runs;
  std::string plan_name;  // with runs: names the Slurm job (the plan file's stem)
  std::string preset;
  std::string variant = "reference";
  std::vector<std::string> methods;
  std::vector<unsigned long> seeds;
  std::filesystem::path out;
  int jobs = 0;        // 0: one per core
  long steps = 0;      // 0: the preset's
  std::vector<std::string> sets;
  std::filesystem::path lesson_binary;  // the `lesson` executable each run is started with
  double report_seconds = 30;           // progress summary interval
};

// The sweep's runs: options.runs, or one per (method, seed) of options.preset, named
// METHOD[-paper]-sSEED.
std::vector<PlannedRun> planned_runs(const SweepOptions& options);

// How load_plan checks a plan's runs before any starts.
struct PlanCheck {
  std::vector<std::string> extra_sets;  // the sweep's own --set, applied after each run's
  // The executable that will train the runs, which resolves each run's config (its presets and
  // keys are its own commit's); empty: this process resolves them.
  std::filesystem::path lesson_binary;
  // The sweep directory: a run already there is only resumed, so its init_from is not needed.
  std::filesystem::path out;
};

// A plan file: TOML with one [[run]] table per run, keys name (required: a letter or digit
// first, then letters, digits, '.', '_', '-'), preset (required), method, variant, seed, steps,
// set (an array of "key=value"), init_from (made absolute). Each run's config is resolved here,
// so that an unknown preset, method or key fails now, naming the file, the line, the run and
// the key, rather than when the run's turn comes.
std::vector<PlannedRun> load_plan(const std::filesystem::path& file, const PlanCheck& check = {});

// Parses "0-9", "1,3,5" or "0-2,7".
std::vector<unsigned long> parse_seed_list(const std::string& text);

struct SweepResult {
  int runs = 0, skipped = 0, failed = 0;
  int queued = 0;  // Slurm: left to a task of an earlier submission still queued or running
};
SweepResult run_sweep(const SweepOptions& options);

// The Slurm backend: one sbatch array for the sweep's unfinished runs, a task each.
struct SlurmOptions {
  std::string partition, time, mem;  // empty: the cluster's defaults
  std::string account, qos, gres;    // empty: none asked for
  int cpus_per_task = 1;             // 1: one learner thread per run
  int signal_seconds = 300;          // SIGUSR1 this long before the time limit
  int throttle = 0;                  // > 0: at most this many tasks at once (--array=...%N)
  std::vector<std::string> sbatch_args;  // passed to sbatch as they are (--sbatch-arg)
  bool dry_run = false;              // write and print the script, do not submit it or record it
};

// A Slurm time limit ("MM", "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS") in seconds;
// a ConfigError naming it if it is none of those.
long slurm_time_seconds(const std::string& time);

// The array script. Task i continues run i if its directory holds a run, else starts it; on
// SIGUSR1 (ahead of the time limit) or SIGTERM it passes the signal to the run, which stops
// with a checkpoint (exit 75), and then requeues the task. Arguments are single-quoted for the
// shell, so every --set value arrives literally.
// tasks (if given) receives the run name of each array task, in task order.
// Runs named in leave_out (still queued or running in Slurm) get no task.
std::string slurm_array_script(const SweepOptions& options, const SlurmOptions& slurm,
                               SweepResult& result, std::vector<std::string>* tasks = nullptr,
                               const std::set<std::string>& leave_out = {});
// Writes DIR/sweep.sbatch and (unless dry_run) submits it with sbatch, run without a shell;
// the job id from sbatch's reply and the run of each array task go into DIR/sweep.json (beside
// the jobs submitted before). Runs still queued or running in an earlier job, or locked by a
// process training in them, get no new task; with nothing left to submit it says so and
// submits nothing. A dry run writes only sweep.sbatch.
SweepResult submit_slurm(const SweepOptions& options, const SlurmOptions& slurm);

// `lesson sweep --status DIR`: every run of the sweep (from DIR/sweep.json, or each run
// directory under DIR where a sweep predates it) and its state, read from its directory:
//   pending  - not started (no config.toml yet)
//   running  - a process holds its train.lock
//   finished - its summary.json says so
//   failed   - its log's last line is an error (detail: that line)
//   stopped  - neither: stopped with a checkpoint or killed; the sweep command resumes it
// For a sweep submitted to Slurm, each run's array task is also looked up with squeue (queued
// or running tasks) and sacct (ended ones), where those commands exist: `slurm` holds the
// task's state (PENDING, RUNNING, COMPLETED, TIMEOUT, FAILED, CANCELLED, ...), empty if
// unknown, and a run Slurm still holds in its queue reads "queued" rather than pending.
struct RunStatus {
  std::string name, state, detail, slurm;
  long env_steps = 0, total_steps = 0;  // from its last progress.csv row and config.toml
  double last_hard_success = std::numeric_limits<double>::quiet_NaN();  // last eval.csv row
};
std::vector<RunStatus> sweep_status(const std::filesystem::path& dir);

}  // namespace lesson::exp
