#include "lesson/io/record.h"

#include <fmt/format.h>

#include <stdexcept>

namespace lesson::io {

Record::Record(std::shared_ptr<const LogColumns> columns) : columns_(std::move(columns)) {
  values_.reserve(columns_->size());
  for (const LogColumn& c : *columns_) values_.push_back(c.fallback);
}

void Record::average(std::string_view name, double value, double seen) {
  double& mean = values_[index(name)];
  mean = seen == 0 ? value : mean + (value - mean) / (seen + 1);
}

bool Record::has(std::string_view name) const {
  for (const LogColumn& c : *columns_)
    if (c.name == name) return true;
  return false;
}

std::vector<std::string> Record::names() const { return column_names(*columns_); }

void Record::set_from(size_t first, const Record& part) {
  const LogColumns& theirs = part.columns();
  for (size_t i = 0; i < theirs.size(); ++i) {
    if (first + i >= values_.size() || (*columns_)[first + i].name != theirs[i].name)
      throw std::logic_error(fmt::format("the log has no column '{}' at position {}", theirs[i].name, first + i));
    values_[first + i] = part.values()[i];
  }
}

std::vector<std::string> column_names(const LogColumns& columns) {
  std::vector<std::string> out;
  out.reserve(columns.size());
  for (const LogColumn& c : columns) out.push_back(c.name);
  return out;
}

size_t Record::index(std::string_view name) const {
  const LogColumns& c = *columns_;
  for (size_t i = 0; i < c.size(); ++i)
    if (c[i].name == name) return i;
  throw std::logic_error(fmt::format(
      "the log has no column '{}': a method declares the columns it writes (hrl::Agent::own_log_columns)",
      name));
}

LogColumns concat_columns(const LogColumns& a, const LogColumns& b) {
  LogColumns out = a;
  for (const LogColumn& c : b) {
    for (const LogColumn& have : out)
      if (have.name == c.name)
        throw std::logic_error(fmt::format("the log column '{}' is declared twice", c.name));
    out.push_back(c);
  }
  return out;
}

}  // namespace lesson::io
