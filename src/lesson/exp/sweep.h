// Many seeds and methods of one preset, each its own `lesson train` process, J at a time.
// Resumable: finished runs are skipped, unfinished ones resumed.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace lesson::exp {

struct SweepOptions {
  std::string preset;
  std::string variant = "reference";
  std::vector<std::string> methods;
  std::vector<unsigned long> seeds;
  std::filesystem::path out;
  int jobs = 0;        // 0: one per core
  long steps = 0;      // 0: the preset's
  std::vector<std::string> sets;
  std::filesystem::path lesson_binary;  // the `lesson` executable to launch
  double report_seconds = 30;           // progress summary interval
};

// Parses "0-9", "1,3,5" or "0-2,7".
std::vector<unsigned long> parse_seed_list(const std::string& text);

struct SweepResult {
  int runs = 0, skipped = 0, failed = 0;
};
SweepResult run_sweep(const SweepOptions& options);

}  // namespace lesson::exp
