// A training run's logs: progress.csv (a row per training episode), eval.csv (a row per
// evaluation) and the TensorBoard event file, all written from one io::Record per row, so that
// the CSV columns, the scalars' tags and what the progress line shows cannot drift apart. The
// progress columns are episode, env_steps, the agent's log_columns() (the shared ones, then the
// method's own) and the wall-clock columns, which always come last (named wall_*).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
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
// method had its own columns) as it reads with them: the new header, then the rows that `keep`
// keeps with NaN in the new columns, for the resume to write. Nothing when its header is already
// `columns`, is empty, or is not `columns` with some left out (the resume's header check then
// refuses it, naming both).
std::optional<std::string> with_missing_columns(const std::filesystem::path& csv,
                                                const std::vector<std::string>& columns,
                                                const std::function<bool(const std::vector<std::string>&)>& keep);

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
