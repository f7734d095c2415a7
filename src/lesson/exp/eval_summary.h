// What a results table reports of a run's evaluation log (eval.csv): how many evaluations, how
// often and how well the hard goal was reached, the first step at a threshold, the mean over a
// window of steps and per fixed stretch of steps. `lesson summary` prints it; docs/results.md's
// rows are its output.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace lesson::exp {

struct SummaryOptions {
  double threshold = 0.9;     // first_at_threshold: the first evaluation at or above this
  long last = 200000;         // the window, unless from/to are given: steps > last step - this
  std::optional<long> from;   // the window [from, to], inclusive at both ends
  std::optional<long> to;
  long every = 0;             // > 0: means per stretch (k * every, (k + 1) * every]
  int tail = 5;               // random-goal success and hard-goal distance over the last `tail`
  std::optional<long> until;  // read the log only to this env step (inclusive): runs compared at
                              // a budget that one of them went past
};

struct EvalSummary {
  std::string label;          // the log's name (its run directory, or NAME of NAME.eval.csv)
  int evaluations = 0;
  long last_step = 0;
  int above_zero = 0;         // evaluations with hard-goal success > 0
  double best = 0;            // the highest hard-goal success, first reached at best_step
  long best_step = 0;
  std::optional<long> first_at_threshold;
  long window_from = 0, window_to = 0;  // the window's bounds as applied (inclusive)
  int window_evaluations = 0;
  double window_mean = 0;     // NaN when the window holds no evaluation
  struct Stretch {
    long from = 0, to = 0;    // (from, to]
    int evaluations = 0;
    double mean = 0;
  };
  std::vector<Stretch> stretches;  // only those holding an evaluation
  double tail_random_min = 0, tail_random_max = 0;
  double tail_distance_min = 0, tail_distance_max = 0;
};

// `input`: a run directory (its eval.csv) or an eval.csv kept on its own. Throws naming the file
// when it is missing, empty (to options.until), or lacks a column.
EvalSummary summarize_eval_log(const std::filesystem::path& input, const SummaryOptions& options);

// "1.5M", "825.5k", "950": steps as the results tables write them.
std::string format_steps(long steps);

// The summaries as a Markdown table (one row each), and with options.every > 0 a second table of
// the per-stretch means.
std::string summary_markdown(const std::vector<EvalSummary>& rows, const SummaryOptions& options);

}  // namespace lesson::exp
