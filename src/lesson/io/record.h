// One log row as named scalars, in the way of SB3's logger.record: each part of a method writes
// its own numbers under their column names, and the CSV row, the TensorBoard scalars and the
// progress line are all read from the one record. A method that logs something new declares the
// column beside its code (hrl::Agent::own_log_columns) and nothing else changes.
#pragma once

#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace lesson::io {

// A column of a log: its name, and the value a row holds where no part wrote one (NaN for a
// measurement, 0 for a count).
struct LogColumn {
  std::string name;
  double fallback = std::numeric_limits<double>::quiet_NaN();
};
using LogColumns = std::vector<LogColumn>;

// The columns are fixed when the record is made: writing a name that no column declares is a
// programming error (std::logic_error naming it), and parts that write different columns from
// two threads (the Trainer's pipelined updates) never touch the same memory.
class Record {
 public:
  Record() : columns_(std::make_shared<const LogColumns>()) {}
  explicit Record(std::shared_ptr<const LogColumns> columns);

  void set(std::string_view name, double value) { values_[index(name)] = value; }
  void add(std::string_view name, double amount) { values_[index(name)] += amount; }
  // The running mean of a value over an episode's updates: `seen` values came before this one
  // (0: this value alone): mean + (value - mean) / (seen + 1).
  void average(std::string_view name, double value, double seen);
  double get(std::string_view name) const { return values_[index(name)]; }
  bool has(std::string_view name) const;

  const LogColumns& columns() const { return *columns_; }
  const std::vector<double>& values() const { return values_; }
  std::vector<std::string> names() const;
  // Values of another record, in its column order, into this one's columns from `first` on
  // (a progress row holds the episode's record after its counters).
  void set_from(size_t first, const Record& part);

 private:
  size_t index(std::string_view name) const;

  std::shared_ptr<const LogColumns> columns_;
  std::vector<double> values_;
};

std::vector<std::string> column_names(const LogColumns& columns);
// Columns `a` then `b`; a name in both is an error that names it.
LogColumns concat_columns(const LogColumns& a, const LogColumns& b);

}  // namespace lesson::io
