// A run directory: its files (RunFiles), the checks on them, and loading and exporting what a
// run trained.
#include "lesson/exp/run.h"

#include <fmt/format.h>

#include <algorithm>

#include "lesson/exp/methods.h"
#include "lesson/hrl/trainer.h"
#include "lesson/io/archive.h"
#include "lesson/io/atomic_file.h"
#include "lesson/rl/state.h"
namespace lesson::exp {
namespace fs = std::filesystem;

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
    return name == "config.toml" || name == "progress.csv" || name == "eval.csv" || name == "closing-evals.csv" ||
           name == "summary.json" ||
           name == "transfer.json" || name == "train.lock" || name == "checkpoints" ||
           name.starts_with("events.out.tfevents.");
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
                                 {from.progress(), staged.progress()}, {from.summary(), staged.summary()},
                                 {from.transfer(), staged.transfer()}, {from.closing_evals(), staged.closing_evals()}})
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

}  // namespace lesson::exp
