// A training run on disk (docs/cli.md, "The run directory"): presets resolved into a TrainConfig,
// config.toml, progress.csv, eval.csv, checkpoints/ and summary.json; resume and evaluation.
#pragma once

#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string_view>
#include <string>
#include <set>
#include <vector>

#include "lesson/io/toml_config.h"
#include "lesson/hrl/config.h"
#include "lesson/hrl/trainer.h"

namespace lesson::exp {

struct PresetRequest {
  std::string preset;               // a name in configs/ or a path to a .toml file
  std::string variant = "reference";  // reference | paper
  std::string method;               // empty: the preset's phi.method
  std::optional<uint64_t> seed;
  std::optional<long> steps;
  std::vector<std::string> sets;    // key=value overrides, applied last
};

// The task presets: configs/*.toml, built into the binary at build time, so that a copied binary
// (an evidence run's) keeps the presets of its commit. LESSON_CONFIGS=DIR reads DIR/*.toml instead.
struct BuiltInPreset {
  const char* name;
  const char* text;
};
std::span<const BuiltInPreset> built_in_presets();  // generated from configs/ (sorted by name)
std::vector<std::string> preset_names();
struct PresetSource {
  std::string origin;  // for errors: the file, or "preset 'ant-maze' (built in)"
  std::string text;
};
// A preset by name, or a .toml file by path.
PresetSource preset_source(const std::string& preset);

// Preset file, then its [paper] table if variant = paper, then the method and its defaults
// (exp::method_defaults), seed and steps, then --set.
// Unknown keys, wrong types and out-of-range values throw ConfigError naming the key.
hrl::TrainConfig resolve_config(const PresetRequest& request);
// The resolved config as TOML (every key), and back.
// A run's config.toml: `config_format` (the version of this layout), then every key. When keys
// are added, kConfigFormat goes up by one and kKeysAdded lists them with that format: a file of
// an older format may lack exactly those, which then take their defaults (the behaviour the run
// had before they existed, as every new key's default must be). Files without config_format
// (format 0) were written before it and hold every key of format 1.
inline constexpr std::string_view kConfigFormatKey = "config_format";
inline constexpr int kConfigFormat = 2;
struct AddedKey {
  int format;           // the first format that writes it
  std::string_view key;
};
inline constexpr std::array<AddedKey, 23> kKeysAdded{{
    // format 2: HESS (phi.method = hess), whose keys no run before it used
    {2, "hess.round_every"},
    {2, "hess.round_steps"},
    {2, "hess.stable"},
    {2, "hess.stable_weight_start"},
    {2, "hess.stable_weight"},
    {2, "hess.stable_after"},
    {2, "hess.prioritized"},
    {2, "hess.hi_ratio"},
    {2, "hess.low_ratio"},
    {2, "hess.active"},
    {2, "hess.cell"},
    {2, "hess.start_explore"},
    {2, "hess.candidates"},
    {2, "hess.radius"},
    {2, "hess.potential_weight"},
    {2, "hess.potential_after"},
    {2, "hess.push"},
    {2, "hess.future_every"},
    {2, "hess.gamma"},
    {2, "hess.future_last_writer"},
    {2, "hess.success_every"},
    {2, "hess.freeze_distance"},
    {2, "eval.phi_snapshots"},
}};
// The keys of `all` missing from `given` that a file of `format` must hold (those added after it
// may be missing), for the error that names them.
std::vector<std::string> missing_config_keys(const std::vector<std::string>& all, const std::set<std::string>& given,
                                             int format, std::span<const AddedKey> added = kKeysAdded);
std::string config_to_toml(hrl::TrainConfig& config);
// Reads a run's config.toml; refuses, naming them, unknown keys, a missing key, or a format
// this build does not read.
hrl::TrainConfig config_from_toml_file(const std::filesystem::path& path);

// One math thread by default: LibTorch intra-op threads and OpenBLAS's own pool.
void configure_threads(int threads);

struct TrainOptions {
  std::filesystem::path out;
  bool resume = false;
  std::optional<long> total_steps;  // on resume: a new total
  // On resume: key=value overrides of keys that change how the run is computed, not what it
  // computes (kResumeKeys: run.learner_threads, same bits on one thread or two, so a run started
  // beside another on one thread can go on alone on two; eval.phi_snapshots, which only writes).
  // Any other key is refused, naming it.
  std::vector<std::string> resume_sets;
  std::optional<std::filesystem::path> init_from;  // transfer: phi + low level from that run
  bool progress = true;             // the live one-line display on stderr
  long stop_after_episodes = -1;    // testing: stop (as if killed) after this many episodes
};

inline constexpr std::string_view kResumeKeys[] = {"run.learner_threads", "eval.phi_snapshots"};

struct TrainResult {
  long episodes = 0, env_steps = 0;
  double last_hard_success = hrl::kNaN, best_hard_success = hrl::kNaN;
  double wall_seconds = 0;  // the run's training wall time, over every process that resumed it
  bool finished = false;
  int stopped_by = 0;  // the signal that stopped the run at an episode boundary (guard.h), or 0
};

// Trains (or resumes) a run in options.out. Checkpoints at every evaluation and at the end.
TrainResult train_run(hrl::TrainConfig config, const TrainOptions& options);

// The run directory's files.
struct RunFiles {
  std::filesystem::path dir;
  std::filesystem::path config() const { return dir / "config.toml"; }
  std::filesystem::path progress() const { return dir / "progress.csv"; }
  std::filesystem::path eval() const { return dir / "eval.csv"; }
  // The closing evaluations (off the interval, at a run's end) that an extension took out of
  // eval.csv, kept here so that no row once written is lost.
  std::filesystem::path closing_evals() const { return dir / "closing-evals.csv"; }
  std::filesystem::path checkpoints() const { return dir / "checkpoints"; }
  std::filesystem::path latest() const { return checkpoints() / "latest.ckpt"; }
  // phi's weights at an evaluation (eval.phi_snapshots), named by the env step.
  std::filesystem::path phi_snapshot(long env_steps) const;
  std::vector<std::filesystem::path> phi_snapshots() const;  // in step order
  std::filesystem::path summary() const { return dir / "summary.json"; }
  std::filesystem::path lock() const { return dir / "train.lock"; }  // held while training
  // Where a transferred run's phi and low level came from (--init-from), written when it starts.
  std::filesystem::path transfer() const { return dir / "transfer.json"; }
};

// Refuses a run directory in which any of the run's own files (config.toml, the CSVs,
// summary.json, transfer.json, train.lock, the event files, checkpoints/ and what it holds) is a
// symbolic link: writes never follow links, and a run whose files point elsewhere is not what it
// looks like.
void check_run_files(const RunFiles& files);
// Removes the temporaries of writes that a killed process left half done (call with the lock).
void remove_stale_temporaries(const RunFiles& files);

// Loads a checkpoint file into the agent; every error names the file. Returns false where the
// file is an export (export_run).
bool load_checkpoint(hrl::Agent& agent, const std::filesystem::path& file);
// Loads a run's latest checkpoint (or `checkpoint`, a file of it such as one that
// eval.keep_all_checkpoints kept) into a fresh agent of its method.
std::unique_ptr<hrl::Agent> load_run(const std::filesystem::path& dir,
                                     const std::filesystem::path& checkpoint = {});
// The same for a hierarchical run (it has a subgoal space); `what` names what needs one, for
// the error a flat run gets.
std::unique_ptr<hrl::Trainer> load_hierarchical_run(const std::filesystem::path& dir,
                                                    const std::string& what);

// A trained agent to share or keep: a new run directory `out` with the run's config.toml,
// eval.csv, progress.csv, summary.json (and transfer.json), and its latest checkpoint (or
// `checkpoint`) saved as an export (rl::StateIo::exporting): every network that acts or
// represents, the counters and the seeds, without the replay buffers, Adam's moments and the
// target networks (an Ant Maze NOR run: 3.2 MB for a checkpoint of 124 MB at 309k steps, which grows with its buffers). The
// export evaluates (`lesson eval`), renders, plots, is measured (`lesson slowness`, also as a
// --compare run) and transfers (--init-from) as the run itself; `train --resume` refuses it,
// since training on from it is not the run continued. Throws if `out` exists, or `dir` is no run
// or has no checkpoint; returns both checkpoints' bytes.
struct ExportResult {
  int64_t env_steps = 0;
  uintmax_t run_checkpoint_bytes = 0, export_bytes = 0;
};
ExportResult export_run(const std::filesystem::path& dir, const std::filesystem::path& out,
                        const std::filesystem::path& checkpoint = {});

}  // namespace lesson::exp
