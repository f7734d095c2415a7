// Learning curves over seeds (Fig. 3 style) and NChain coverage (Fig. 2b style), drawn by
// gnuplot (Debian's gnuplot-nox) from the runs' CSV logs.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "lesson/exp/stats.h"

namespace lesson::exp {

struct RunCurve {
  std::string label;   // the group it belongs to (method, with "-paper" for the paper variant)
  std::string env;     // empty for a log file given on its own
  std::string metric;  // the metric read (the one "auto" resolved to)
  std::vector<double> x, y;
};

// One run directory's curve. metric: hard_success | random_success (eval.csv, against
// env_steps) or coverage (progress.csv, against episodes); "auto": coverage for NChain,
// hard_success otherwise. `run` may also be a log file on its own (an eval.csv or progress.csv
// kept as evidence): labelled by its file name without ".eval.csv", "auto" reading coverage
// where the header has it.
RunCurve read_run_curve(const std::filesystem::path& run, const std::string& metric);

// The name of a log kept on its own: its file name without ".csv", and without ".eval" before it
// (docs/evidence/NAME.eval.csv -> NAME; NAME.progress.csv -> NAME.progress).
std::string log_file_label(const std::filesystem::path& file);

// Run directories under each path (a path that is itself a run, or a .csv log, counts as one).
std::vector<std::filesystem::path> find_runs(const std::vector<std::filesystem::path>& paths);

struct GroupCurve {
  std::string label;
  std::vector<double> x;
  std::vector<MeanBand> y;
};
// Per label, the across-run mean and band at every x that at least one run reached.
std::vector<GroupCurve> aggregate(const std::vector<RunCurve>& runs);

// A curves file is what plot_runs writes with PlotOptions::csv (label, env_steps or episodes,
// seeds, mean, low, high): is_curves_file looks at its header only. read_curves_file gives its
// groups in file order, and the name of its x column (env_steps or episodes) in x_column.
bool is_curves_file(const std::filesystem::path& path);
std::vector<GroupCurve> read_curves_file(const std::filesystem::path& path, std::string* x_column = nullptr);

struct PlotOptions {
  std::filesystem::path out;  // .png
  int width = 900, height = 560;
  std::string title;          // default: from the env and metric
  std::string metric = "auto";
  std::filesystem::path csv;  // also the curves as CSV (label, x, seeds, mean, low, high); empty: none
  // One label per path given to plot_runs, for every run under it (variants of one method
  // side by side); empty: each run's phi.method (with "-paper" for the paper's low level).
  std::vector<std::string> labels;
};
// Text for a gnuplot single-quoted string: every ' doubled (a title "the code's" or a run path
// with a quote would otherwise end the string and break the script).
std::string gnuplot_quoted(std::string_view text);

// Draws `png` with gnuplot. `data` goes into a fresh file in the temporary directory and the
// drawing into a fresh file beside `png` (io::TempFile: new names, never a planted link);
// script(tmp_png, data_file) gives the script that reads the one and draws into the other. The
// drawing replaces png only if gnuplot succeeds; both temporaries are gone afterwards, whatever
// happens. Throws with gnuplot's exit code.
void run_gnuplot(const std::function<std::string(const std::filesystem::path& tmp_png,
                                                 const std::filesystem::path& data_file)>& script,
                 const std::filesystem::path& png, const std::string& data);

// Writes the PNG (atomically); throws with gnuplot's message if it fails. A path may be a run
// directory, a sweep, a log kept on its own, or a curves file (an earlier figure's --csv), whose
// curves are drawn as they are: that is how a figure is redrawn from docs/evidence alone.
void plot_runs(const std::vector<std::filesystem::path>& paths, const PlotOptions& options);

}  // namespace lesson::exp
