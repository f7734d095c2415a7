#include "lesson/exp/eval_summary.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "lesson/exp/plot.h"
#include "lesson/io/csv.h"

namespace lesson::exp {
namespace fs = std::filesystem;

std::string format_steps(long steps) {
  auto trimmed = [](double v) {
    std::string s = fmt::format("{:.4f}", v);
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
    return s;
  };
  if (std::labs(steps) >= 1000000) return trimmed(steps / 1e6) + "M";
  if (std::labs(steps) >= 1000) return trimmed(steps / 1e3) + "k";
  return std::to_string(steps);
}

EvalSummary summarize_eval_log(const fs::path& input, const SummaryOptions& o) {
  const bool dir = fs::is_directory(input);
  const fs::path file = dir ? input / "eval.csv" : input;
  if (!fs::exists(file))
    throw std::runtime_error(dir ? fmt::format("summary: {} does not exist (the run has not evaluated yet)", file.string())
                                 : fmt::format("summary: {} is neither a run directory nor an eval.csv", input.string()));
  const io::CsvTable table(file);
  if (table.rows() == 0) throw std::runtime_error(fmt::format("summary: {} holds no evaluation", file.string()));
  const size_t si = table.column("env_steps"), hi = table.column("hard_success"),
               ri = table.column("random_success"), di = table.column("hard_final_distance");
  // The rows read: all, or those to --until (a log is in step order).
  size_t rows = table.rows();
  if (o.until) {
    rows = 0;
    while (rows < table.rows() && table.integer(rows, si) <= *o.until) ++rows;
    if (rows == 0)
      throw std::runtime_error(fmt::format("summary: {} holds no evaluation at or before --until {} (its first is at {})",
                                           file.string(), *o.until, table.integer(0, si)));
  }
  EvalSummary s;
  s.label = dir ? input.filename().string() : log_file_label(input);
  if (s.label.empty()) s.label = input.parent_path().filename().string();  // "runs/x/"
  s.evaluations = static_cast<int>(rows);
  s.last_step = table.integer(rows - 1, si);
  s.window_from = o.from.value_or(s.last_step - o.last + 1);
  s.window_to = o.to.value_or(s.last_step);
  double window_sum = 0;
  s.best = -1;
  for (size_t r = 0; r < rows; ++r) {
    const long step = table.integer(r, si);
    const double h = table.number(r, hi);
    if (h > 0) ++s.above_zero;
    if (h > s.best) {
      s.best = h;
      s.best_step = step;
    }
    if (!s.first_at_threshold && h >= o.threshold) s.first_at_threshold = step;
    if (step >= s.window_from && step <= s.window_to) {
      window_sum += h;
      ++s.window_evaluations;
    }
    if (o.every > 0) {
      const long k = (step - 1) / o.every;  // the stretch (k * every, (k + 1) * every]
      if (s.stretches.empty() || s.stretches.back().from != k * o.every)
        s.stretches.push_back({k * o.every, (k + 1) * o.every, 0, 0});
      auto& st = s.stretches.back();
      st.mean += h;
      ++st.evaluations;
    }
  }
  s.window_mean = s.window_evaluations > 0 ? window_sum / s.window_evaluations : NAN;
  for (auto& st : s.stretches) st.mean /= st.evaluations;
  const size_t tail_from = rows - std::min<size_t>(rows, static_cast<size_t>(std::max(o.tail, 1)));
  s.tail_random_min = s.tail_distance_min = INFINITY;
  s.tail_random_max = s.tail_distance_max = -INFINITY;
  for (size_t r = tail_from; r < rows; ++r) {
    const double rs = table.number(r, ri), d = table.number(r, di);
    s.tail_random_min = std::min(s.tail_random_min, rs);
    s.tail_random_max = std::max(s.tail_random_max, rs);
    s.tail_distance_min = std::min(s.tail_distance_min, d);
    s.tail_distance_max = std::max(s.tail_distance_max, d);
  }
  return s;
}

std::string summary_markdown(const std::vector<EvalSummary>& rows, const SummaryOptions& o) {
  std::string text = fmt::format(
      "| run | evaluations | hard-goal success above 0 | best | mean over the window | first >= {:g} | "
      "random-goal success, last {} | hard-goal final distance, last {} |\n|---|---|---|---|---|---|---|---|\n",
      o.threshold, o.tail, o.tail);
  for (const auto& s : rows) {
    // --last's window is (last - n, last]: it is named by its open end, "351k-551k", as a
    // reader says "the last 200k"; --from's window is inclusive and named as given.
    const long shown_from = o.from ? s.window_from : s.window_from - 1;
    const std::string best = s.best > 0 ? fmt::format("{:.1f} ({})", s.best, format_steps(s.best_step)) : "0.0";
    const std::string window =
        s.window_evaluations == 0
            ? fmt::format("none in {}-{}", format_steps(shown_from), format_steps(s.window_to))
            : fmt::format("{:.2f} ({} evaluations, {}-{})", s.window_mean, s.window_evaluations,
                          format_steps(shown_from), format_steps(s.window_to));
    text += fmt::format("| {} | {} to {} | {} | {} | {} | {} | {:.1f}-{:.1f} | {:.1f}-{:.1f} |\n", s.label,
                        s.evaluations, format_steps(s.last_step), s.above_zero, best, window,
                        s.first_at_threshold ? format_steps(*s.first_at_threshold) : "not reached",
                        s.tail_random_min, s.tail_random_max, s.tail_distance_min, s.tail_distance_max);
  }
  if (o.every <= 0) return text;
  long end = 0;
  for (const auto& s : rows)
    if (!s.stretches.empty()) end = std::max(end, s.stretches.back().to);
  text += "\n| run |";
  std::string rule = "|---|";
  for (long a = 0; a < end; a += o.every) {
    text += fmt::format(" {}-{} |", format_steps(a), format_steps(a + o.every));
    rule += "---|";
  }
  text += "\n" + rule + "\n";
  for (const auto& s : rows) {
    text += "| " + s.label + " |";
    for (long a = 0; a < end; a += o.every) {
      auto st = std::find_if(s.stretches.begin(), s.stretches.end(), [&](const auto& x) { return x.from == a; });
      text += st == s.stretches.end() ? " |" : fmt::format(" {:.2f} |", st->mean);
    }
    text += "\n";
  }
  return text;
}

}  // namespace lesson::exp
