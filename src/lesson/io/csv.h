// Plain CSV logs (one row per evaluation or log interval) that survive crashes and resumes.
// Values are never quoted, so they must not contain commas or line breaks.
#pragma once

#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace lesson::io {

class CsvWriter {
 public:
  // Not resuming: creates or truncates the file and writes the header. Resuming: appends to
  // the existing file after checking that its header equals `columns` (throws naming the
  // file otherwise); a missing or empty file is started afresh, and a torn last line left by
  // a crash is cut off.
  CsvWriter(std::filesystem::path path, std::vector<std::string> columns, bool resume);
  ~CsvWriter();
  CsvWriter(const CsvWriter&) = delete;
  CsvWriter& operator=(const CsvWriter&) = delete;

  // Appends one row and flushes it. Throws if the number of values differs from the number
  // of columns, if a value contains a comma or line break, or if writing fails.
  void row(const std::vector<std::string>& values);

  const std::filesystem::path& path() const { return path_; }
  const std::vector<std::string>& columns() const { return columns_; }

 private:
  std::filesystem::path path_;
  std::vector<std::string> columns_;
  std::FILE* file_ = nullptr;
};

// Shortest text that reads back as the same double ("0.1", "1e-07"); integral values
// (exactly representable, |v| < 2^53) print as integers ("125000", not "125000.0").
std::string fmt_num(double v);

// Every line split at commas, header first. Throws std::runtime_error naming the file if it
// cannot be read.
std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& path);

// Atomically rewrites the file with its header and only the rows for which keep(row) is true,
// e.g. dropping rows logged after the checkpoint a run resumes from. Rows whose field count
// differs from the header's (a line torn by a crash) are dropped without asking keep.
void truncate_csv_rows(const std::filesystem::path& path,
                       const std::function<bool(const std::vector<std::string>& row)>& keep);

}  // namespace lesson::io
