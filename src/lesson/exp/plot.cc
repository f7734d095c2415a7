#include "lesson/exp/plot.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>

#include "lesson/exp/process.h"
#include "lesson/io/atomic_file.h"
#include "lesson/io/csv.h"
#include "lesson/io/toml_config.h"

namespace lesson::exp {
namespace fs = std::filesystem;

namespace {

std::string config_value(const io::FlatConfig& c, const std::string& key) {
  for (const auto& [k, v] : c)
    if (k == key) return v;
  return "";
}


bool has_columns(const std::vector<std::string>& header, std::initializer_list<std::string_view> names) {
  for (auto n : names)
    if (std::find(header.begin(), header.end(), n) == header.end()) return false;
  return true;
}

}  // namespace

bool is_curves_file(const fs::path& path) {
  if (!fs::is_regular_file(path) || path.extension() != ".csv") return false;
  return has_columns(io::CsvTable(path).header(), {"label", "seeds", "mean", "low", "high"});
}

std::vector<GroupCurve> read_curves_file(const fs::path& path, std::string* x_column) {
  const io::CsvTable table(path);
  const auto& h = table.header();
  const bool episodes = std::find(h.begin(), h.end(), "episodes") != h.end();
  if (!episodes && std::find(h.begin(), h.end(), "env_steps") == h.end())
    throw std::runtime_error(fmt::format("plot: {} has neither an env_steps nor an episodes column", path.string()));
  if (x_column) *x_column = episodes ? "episodes" : "env_steps";
  const size_t li = table.column("label"), xi = table.column(episodes ? "episodes" : "env_steps"),
               ni = table.column("seeds"), mi = table.column("mean"), lo = table.column("low"),
               hi = table.column("high");
  std::vector<GroupCurve> groups;
  for (size_t r = 0; r < table.rows(); ++r) {
    const std::string& label = table.text(r, li);
    auto g = std::find_if(groups.begin(), groups.end(), [&](const GroupCurve& c) { return c.label == label; });
    if (g == groups.end()) {
      groups.push_back({label, {}, {}});
      g = groups.end() - 1;
    }
    MeanBand b;
    b.mean = table.number(r, mi);
    b.low = table.number(r, lo);
    b.high = table.number(r, hi);
    b.n = static_cast<int>(table.integer(r, ni));
    g->x.push_back(table.number(r, xi));
    g->y.push_back(b);
  }
  if (groups.empty()) throw std::runtime_error(fmt::format("plot: {} holds no curve", path.string()));
  return groups;
}

std::string log_file_label(const fs::path& file) {
  std::string label = file.stem().string();
  if (label.size() > 5 && label.ends_with(".eval")) label.resize(label.size() - 5);
  return label;
}

RunCurve read_run_curve(const fs::path& run, const std::string& metric_in) {
  RunCurve c;
  const bool log_file = fs::is_regular_file(run);
  std::string metric = metric_in;
  if (log_file) {
    // A log on its own (an evidence file such as docs/evidence/NAME.eval.csv): named by its file,
    // its metric read from its header (coverage for a progress.csv, else hard-goal success).
    c.label = log_file_label(run);
  } else {
    const io::FlatConfig config = io::flatten_toml_file(run / "config.toml");
    c.env = config_value(config, "run.env");
    c.label = config_value(config, "phi.method");
    if (config_value(config, "low.algo") == "sac") c.label += "-paper";
  }
  if (metric == "auto" && !log_file) metric = c.env == "nchain" ? "coverage" : "hard_success";
  c.metric = metric;
  const fs::path file = log_file ? run : run / (metric == "coverage" ? "progress.csv" : "eval.csv");
  if (!fs::exists(file)) return c;  // a run that has not logged yet
  const io::CsvTable table(file);
  if (table.header().empty()) {
    if (log_file) throw std::runtime_error(fmt::format("plot: {} is empty (no CSV header)", run.string()));
    return c;
  }
  if (metric == "auto") {
    const auto& h = table.header();
    c.metric = metric = std::find(h.begin(), h.end(), "coverage") != h.end() ? "coverage" : "hard_success";
  }
  const bool coverage = metric == "coverage";
  const size_t xi = table.column(coverage ? "episode" : "env_steps");
  const size_t yi = table.column(metric);
  for (size_t r = 0; r < table.rows(); ++r) {
    // Episodes are 0-based in the log; the curve counts episodes completed.
    c.x.push_back(table.number(r, xi) + (coverage ? 1 : 0));
    c.y.push_back(table.number(r, yi));
  }
  return c;
}

std::vector<fs::path> find_runs(const std::vector<fs::path>& paths) {
  std::vector<fs::path> runs;
  for (const auto& p : paths) {
    if (fs::exists(p / "config.toml") || (fs::is_regular_file(p) && p.extension() == ".csv")) {
      runs.push_back(p);
      continue;
    }
    if (!fs::is_directory(p))
      throw std::runtime_error(fmt::format("{} is neither a run directory nor a .csv log", p.string()));
    std::vector<fs::path> found;
    for (const auto& e : fs::directory_iterator(p))
      if (e.is_directory() && fs::exists(e.path() / "config.toml")) found.push_back(e.path());
    if (found.empty()) throw std::runtime_error(fmt::format("{} holds no run directories", p.string()));
    std::sort(found.begin(), found.end());
    runs.insert(runs.end(), found.begin(), found.end());
  }
  return runs;
}

std::vector<GroupCurve> aggregate(const std::vector<RunCurve>& runs) {
  std::vector<std::string> labels;
  for (const auto& r : runs)
    if (std::find(labels.begin(), labels.end(), r.label) == labels.end()) labels.push_back(r.label);
  std::vector<GroupCurve> out;
  for (const auto& label : labels) {
    std::map<double, std::vector<double>> at;
    for (const auto& r : runs)
      if (r.label == label)
        for (size_t i = 0; i < r.x.size(); ++i) at[r.x[i]].push_back(r.y[i]);
    GroupCurve g{label, {}, {}};
    for (const auto& [x, ys] : at) {
      g.x.push_back(x);
      g.y.push_back(mean_band(ys));
    }
    out.push_back(std::move(g));
  }
  return out;
}

std::string gnuplot_quoted(std::string_view text) {
  std::string out;
  for (char c : text) {
    out += c;
    if (c == '\'') out += '\'';
  }
  return out;
}

void run_gnuplot(const std::function<std::string(const fs::path& tmp_png, const fs::path& data_file)>& script,
                 const fs::path& png, const std::string& data) {
  io::TempFile data_file(fs::temp_directory_path(), "lesson_plot_", ".dat");
  data_file.write(data);
  data_file.close();
  io::TempFile tmp_png = io::TempFile::beside(png, ".png");
  tmp_png.close();  // gnuplot fills it by name
  const std::string text = script(tmp_png.path(), data_file.path());
  // gnuplot's own messages go to a log of their own, shown only if the drawing fails (its
  // warnings, such as an empty range, are not ours to print).
  io::TempFile log(fs::temp_directory_path(), "lesson_gnuplot_", ".log");
  log.close();
  FILE* gp = popen(fmt::format("gnuplot > {} 2>&1", shell_quote(log.path().string())).c_str(), "w");
  if (!gp) throw std::runtime_error("could not start gnuplot (install gnuplot-nox: scripts/setup)");
  std::fputs(text.c_str(), gp);
  const int rc = pclose(gp);
  std::error_code ec;
  if (rc != 0 || fs::file_size(tmp_png.path(), ec) == 0)
    throw std::runtime_error(fmt::format("gnuplot failed (exit {}) drawing {}: {}", rc, png.string(),
                                         last_line(log.path())));
  tmp_png.commit(png);
}

void plot_runs(const std::vector<fs::path>& paths, const PlotOptions& o) {
  if (!o.labels.empty() && o.labels.size() != paths.size())
    throw std::runtime_error(fmt::format("plot: {} labels for {} directories (one label per directory)",
                                         o.labels.size(), paths.size()));
  std::vector<RunCurve> curves;
  // Curves kept from an earlier figure (its --csv): drawn as they are, after the runs' own.
  std::vector<GroupCurve> kept;
  std::string metric;  // the first input's; every other must log the same
  auto same_metric = [&](const std::string& m, const std::string& what) {
    if (metric.empty()) metric = m;
    if (m != metric)
      throw std::runtime_error(
          fmt::format("plot: {} logs {} where the first log has {}; one metric per figure", what, m, metric));
  };
  for (size_t i = 0; i < paths.size(); ++i) {
    if (is_curves_file(paths[i])) {
      std::string x_column;
      auto groups = read_curves_file(paths[i], &x_column);
      if (!o.labels.empty()) {
        if (groups.size() != 1)
          throw std::runtime_error(fmt::format(
              "plot: {} holds {} curves, so one --label cannot name them (they keep the file's labels only "
              "when no --label is given)",
              paths[i].string(), groups.size()));
        groups.front().label = o.labels[i];
      }
      // A kept success curve does not say which success it was: --metric says, hard-goal by default.
      const bool coverage = x_column == "episodes";
      const std::string m = coverage ? "coverage" : o.metric == "auto" ? "hard_success" : o.metric;
      if (o.metric != "auto" && (o.metric == "coverage") != coverage)
        throw std::runtime_error(fmt::format("plot: {} holds curves against {}, which --metric {} cannot draw",
                                             paths[i].string(), x_column, o.metric));
      same_metric(m, paths[i].string());
      for (auto& g : groups) kept.push_back(std::move(g));
      continue;
    }
    for (const auto& run : find_runs({paths[i]})) {
      curves.push_back(read_run_curve(run, o.metric));
      if (!o.labels.empty()) curves.back().label = o.labels[i];
      same_metric(curves.back().metric, curves.back().label);
    }
  }
  std::string env;  // the first run's that names one (a log file on its own does not)
  for (const auto& c : curves)
    if (env.empty()) env = c.env;
  auto groups = aggregate(curves);
  std::map<std::string, int> seeds;
  for (const auto& c : curves) ++seeds[c.label];
  for (auto& g : kept) {
    for (const auto& b : g.y) seeds[g.label] = std::max(seeds[g.label], b.n);
    groups.push_back(std::move(g));
  }

  // Data blocks, one per group, separated by two blank lines (gnuplot's `index`).
  std::string data;
  for (const auto& g : groups) {
    for (size_t i = 0; i < g.x.size(); ++i)
      // Every metric is a fraction: the drawn band stops at 0 and 1 (the CSV keeps the t band).
      data += fmt::format("{} {} {} {}\n", g.x[i], g.y[i].mean, std::max(g.y[i].low, 0.0),
                          std::min(g.y[i].high, 1.0));
    data += "\n\n";
  }
  if (!o.csv.empty()) {
    // The curves CSV is never quoted (io/csv.h), so a label it keeps must be one plain field.
    for (const auto& g : groups)
      if (g.label.find_first_of(",\n\r") != std::string::npos)
        throw std::runtime_error(fmt::format(
            "plot: the label '{}' holds a comma or a line break, which the curves file {} (--csv) cannot keep",
            g.label, o.csv.string()));
    std::string text = fmt::format("label,{},seeds,mean,low,high\n", metric == "coverage" ? "episodes" : "env_steps");
    for (const auto& g : groups)
      for (size_t i = 0; i < g.x.size(); ++i)
        text += fmt::format("{},{},{},{},{},{}\n", g.label, io::fmt_num(g.x[i]), g.y[i].n, io::fmt_num(g.y[i].mean),
                            io::fmt_num(g.y[i].low), io::fmt_num(g.y[i].high));
    io::write_file_atomic(o.csv, text);
  }
  const bool coverage = metric == "coverage";
  const std::string title =
      !o.title.empty() ? o.title
                       : fmt::format("{}{} (mean and 95% CI over seeds)", env.empty() ? "" : env + ": ",
                                     coverage ? "states visited" : metric == "hard_success"
                                                                       ? "hard-goal success rate"
                                                                       : "random-goal success rate");
  auto script_for = [&](const fs::path& tmp_png, const fs::path& data_file) {
  std::string script = fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'sans,11'\n"
      "set output '{}'\n"
      "set title '{}' noenhanced\n"
      "set xlabel '{}'\nset ylabel '{}'\n"
      "set key {} box opaque noenhanced\nset grid\nset yrange [0:{}]\n"
      "set style fill transparent solid 0.2 noborder\n",
      o.width, o.height, gnuplot_quoted(tmp_png.string()), gnuplot_quoted(title), coverage ? "episodes" : "environment steps",
      coverage ? "coverage (fraction of the 64 states)" : "success rate",
      // Coverage curves rise early and level off above the key; success curves rise at any
      // time (NOR's at 79k on Point Maze), so their key goes under the plot, clear of them all.
      coverage ? "bottom right" : "below center horizontal",
      1.05);
  // gnuplot's own bottom margin lets a key below overlap the x label: room for the tick labels,
  // the label, and at least two entries a row.
  if (!coverage) script += fmt::format("set format x '%.1s%c'\nset bmargin {}\n", 5 + (groups.size() + 1) / 2);
  std::string plots;
  const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"};
  for (size_t i = 0; i < groups.size(); ++i) {
    const char* color = colors[i % 7];
    if (!plots.empty()) plots += ", ";
    plots += fmt::format(
        "'{0}' index {1} using 1:3:4 with filledcurves lc rgb '{2}' notitle, "
        "'{0}' index {1} using 1:2 with {6} lw 2 lc rgb '{2}' title '{3} ({4} seed{5})'",
        gnuplot_quoted(data_file.string()), i, color, gnuplot_quoted(groups[i].label), seeds[groups[i].label],
        seeds[groups[i].label] == 1 ? "" : "s",
        // A single evaluation is a point: a line through one point draws nothing.
        groups[i].x.size() < 2 ? "points pt 7 ps 1.2" : "lines");
  }
  script += "plot " + plots + "\n";
  return script;
  };
  run_gnuplot(script_for, o.out, data);
}

}  // namespace lesson::exp
