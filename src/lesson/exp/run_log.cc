#include "lesson/exp/run_log.h"

#include <cmath>
#include <limits>


namespace lesson::exp {
namespace {

std::shared_ptr<const io::LogColumns> progress_schema(const hrl::Agent& agent) {
  const io::LogColumns counters{{"episode", 0}, {"env_steps", 0}};
  const io::LogColumns wall{{"wall_time_s"}, {"wall_steps_per_s"}};
  return std::make_shared<const io::LogColumns>(
      io::concat_columns(io::concat_columns(counters, *agent.log_columns()), wall));
}

const std::shared_ptr<const io::LogColumns>& eval_schema() {
  static const auto schema = std::make_shared<const io::LogColumns>(io::LogColumns{
      {"episode", 0}, {"env_steps", 0},
      {"hard_success"}, {"random_success"},
      // The mean distance to the goal where the rollouts ended (x, y; x, y, z in Fall).
      {"hard_final_distance"}, {"random_final_distance"},
      {"wall_time_s"}});
  return schema;
}

// The CSV row and the TensorBoard scalars (against env steps) of one record.
void write(const io::Record& row, io::CsvWriter& csv, io::EventWriter& events, const std::string& group) {
  std::vector<std::string> fields;
  fields.reserve(row.values().size());
  for (double v : row.values()) fields.push_back(io::fmt_num(v));
  csv.row(fields);
  const auto step = static_cast<int64_t>(row.get("env_steps"));
  const io::LogColumns& columns = row.columns();
  for (size_t i = 0; i < columns.size(); ++i) {
    const double v = row.values()[i];
    if (columns[i].name == "episode" || columns[i].name == "env_steps" || std::isnan(v)) continue;
    events.add_scalar(group + "/" + columns[i].name, v, step);
  }
  events.flush();
}

}  // namespace

std::vector<std::string> progress_columns(const hrl::Agent& agent) { return io::column_names(*progress_schema(agent)); }

const std::vector<std::string>& eval_columns() {
  static const std::vector<std::string> c = io::column_names(*eval_schema());
  return c;
}

std::optional<std::string> with_missing_columns(const std::filesystem::path& csv,
                                                const std::vector<std::string>& columns,
                                                const std::function<bool(const std::vector<std::string>&)>& keep) {
  const io::CsvTable table(csv);
  const std::vector<std::string>& had = table.header();
  if (had.empty() || had == columns) return std::nullopt;
  // The old header must be the new one with columns left out, in the same order.
  std::vector<long> from;  // for each new column, its index in the old rows (-1: missing)
  size_t next = 0;
  for (const std::string& c : columns) {
    const bool there = next < had.size() && had[next] == c;
    from.push_back(there ? static_cast<long>(next++) : -1);
  }
  if (next != had.size()) return std::nullopt;
  const std::string missing = io::fmt_num(std::numeric_limits<double>::quiet_NaN());
  std::string text;
  auto line = [&](auto field) {
    for (size_t i = 0; i < columns.size(); ++i) text += (i ? "," : "") + field(i);
    text += "\n";
  };
  line([&](size_t i) { return columns[i]; });
  std::vector<std::string> row(had.size());
  for (size_t r = 0; r < table.rows(); ++r) {
    for (size_t c = 0; c < had.size(); ++c) row[c] = table.text(r, c);
    if (keep(row))
      line([&](size_t i) { return from[i] < 0 ? missing : row[static_cast<size_t>(from[i])]; });
  }
  return text;
}

RunLog::RunLog(const std::filesystem::path& dir, const hrl::Agent& agent, bool resume)
    : progress_schema_(progress_schema(agent)),
      eval_schema_(eval_schema()),
      progress_row_(progress_schema_),
      eval_row_(eval_schema_),
      progress_(dir / "progress.csv", io::column_names(*progress_schema_), resume),
      eval_(dir / "eval.csv", io::column_names(*eval_schema_), resume),
      events_(dir) {}

const io::Record& RunLog::episode(const hrl::EpisodeStats& stats, double wall_s, double steps_per_s) {
  io::Record& row = progress_row_;
  row.set("episode", static_cast<double>(stats.episode));
  row.set("env_steps", static_cast<double>(stats.env_steps));
  row.set_from(2, stats);  // after episode and env_steps
  row.set("wall_time_s", wall_s);
  row.set("wall_steps_per_s", steps_per_s);
  write(row, progress_, events_, "train");
  return row;
}

const io::Record& RunLog::evaluation(const hrl::EvalStats& e, double wall_s) {
  io::Record& row = eval_row_;
  row.set("episode", static_cast<double>(e.episode));
  row.set("env_steps", static_cast<double>(e.env_steps));
  row.set("hard_success", e.hard_success);
  row.set("random_success", e.random_success);
  row.set("hard_final_distance", e.hard_final_distance);
  row.set("random_final_distance", e.random_final_distance);
  row.set("wall_time_s", wall_s);
  write(row, eval_, events_, "eval");
  return row;
}

}  // namespace lesson::exp
