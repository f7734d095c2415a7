// A training run's logs: progress.csv (a row per training episode), eval.csv (a row per
// evaluation) and the TensorBoard event file, all written from one io::Record per row, so that
// the CSV columns, the scalars' tags and what the progress line shows cannot drift apart. The
// progress columns are episode, env_steps, the agent's log_columns() (the shared ones, then the
// method's own) and the wall-clock columns, which always come last (named wall_*).
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "lesson/hrl/agent.h"
#include "lesson/io/csv.h"
#include "lesson/io/event_writer.h"
#include "lesson/io/record.h"

namespace lesson::exp {

// The header of progress.csv for the agent's method, and of eval.csv.
std::vector<std::string> progress_columns(const hrl::Agent& agent);
const std::vector<std::string>& eval_columns();

// A log written before some of these columns existed (a HESS run's progress.csv from before the
// method had its own columns) gains them, NaN in its rows, so that the run resumes with the new
// columns; it is rewritten atomically. Returns whether it was. A header that is not the columns
// with some left out is not touched (the resume's header check refuses it, naming both).
bool add_missing_columns(const std::filesystem::path& csv, const std::vector<std::string>& columns);

class RunLog {
 public:
  // resume: append to the files (their headers checked against the columns), else start them.
  RunLog(const std::filesystem::path& dir, const hrl::Agent& agent, bool resume);

  // One training episode's row: its record, then the run's wall time and speed so far.
  const io::Record& episode(const hrl::EpisodeStats& stats, double wall_s, double steps_per_s);
  // One evaluation's row, then the wall time.
  const io::Record& evaluation(const hrl::EvalStats& stats, double wall_s);

 private:
  std::shared_ptr<const io::LogColumns> progress_schema_, eval_schema_;
  io::Record progress_row_, eval_row_;
  io::CsvWriter progress_, eval_;
  io::EventWriter events_;
};

}  // namespace lesson::exp
