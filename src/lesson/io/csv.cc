#include "lesson/io/csv.h"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "lesson/io/atomic_file.h"

namespace lesson::io {
namespace {

std::string join_line(const std::vector<std::string>& values, bool newline = true) {
  std::string line;
  for (size_t i = 0; i < values.size(); ++i) {
    if (i) line += ',';
    line += values[i];
  }
  if (newline) line += '\n';
  return line;
}

std::vector<std::string> split_line(std::string_view line) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);  // files edited on Windows
  std::vector<std::string> fields;
  for (size_t start = 0;;) {
    size_t comma = line.find(',', start);
    fields.emplace_back(line.substr(start, comma - start));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

// The offset just past the file's last '\n' (0 if it has none), scanning back from the end so
// that a long log is not read whole.
uintmax_t end_of_last_line(const std::filesystem::path& path, uintmax_t size) {
  std::ifstream in(path, std::ios::binary);
  char buf[4096];
  for (uintmax_t end = size; end > 0;) {
    uintmax_t begin = end > sizeof buf ? end - sizeof buf : 0;
    in.seekg(static_cast<std::streamoff>(begin));
    in.read(buf, static_cast<std::streamsize>(end - begin));
    if (!in) throw std::runtime_error(fmt::format("cannot read CSV {}", path.string()));
    for (uintmax_t i = end - begin; i > 0; --i)
      if (buf[i - 1] == '\n') return begin + i;
    end = begin;
  }
  return 0;
}

}  // namespace

CsvWriter::CsvWriter(std::filesystem::path path, std::vector<std::string> columns, bool resume)
    : path_(std::move(path)), columns_(std::move(columns)) {
  std::error_code ec;
  uintmax_t size = std::filesystem::file_size(path_, ec);
  bool append = resume && !ec && size > 0;
  bool missing_newline = false;
  if (append) {
    std::ifstream in(path_);
    std::string header;
    std::getline(in, header);
    if (split_line(header) != columns_)
      throw std::runtime_error(fmt::format("CSV {}: its header '{}' differs from the expected '{}'",
                                           path_.string(), header, join_line(columns_, false)));
    // A crash can leave half a row at the end: cut it so new rows start on a line of their
    // own. If even the header lacks its newline, it is complete (it matched) and just needs one.
    uintmax_t cut = end_of_last_line(path_, size);
    if (cut == 0)
      missing_newline = true;
    else if (cut < size)
      std::filesystem::resize_file(path_, cut);
  }
  file_ = std::fopen(path_.c_str(), append ? "a" : "w");
  if (!file_)
    throw std::runtime_error(
        fmt::format("cannot open CSV {}: {}", path_.string(), std::strerror(errno)));
  if (missing_newline) std::fputc('\n', file_);
  if (!append) {
    std::string header = join_line(columns_);
    std::fwrite(header.data(), 1, header.size(), file_);
  }
  if (std::fflush(file_) != 0)
    throw std::runtime_error(
        fmt::format("cannot write CSV {}: {}", path_.string(), std::strerror(errno)));
}

CsvWriter::~CsvWriter() {
  if (file_) std::fclose(file_);
}

void CsvWriter::row(const std::vector<std::string>& values) {
  if (values.size() != columns_.size())
    throw std::runtime_error(fmt::format("CSV {}: a row of {} values for {} columns",
                                         path_.string(), values.size(), columns_.size()));
  for (size_t i = 0; i < values.size(); ++i)
    if (values[i].find_first_of(",\r\n") != std::string::npos)
      throw std::runtime_error(
          fmt::format("CSV {}: column '{}' value '{}' contains a comma or "
                      "line break",
                      path_.string(), columns_[i], values[i]));
  std::string line = join_line(values);
  // Flushed per row so a crash loses at most the row being written.
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0)
    throw std::runtime_error(
        fmt::format("cannot write CSV {}: {}", path_.string(), std::strerror(errno)));
}

std::string fmt_num(double v) {
  // Below 2^53 every integral double is exact, so printing it as an integer loses nothing.
  if (std::isfinite(v) && v == std::trunc(v) && std::fabs(v) < 9007199254740992.0)
    return fmt::format("{}", static_cast<int64_t>(v));
  return fmt::format("{}", v);
}

std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& path) {
  std::string text = read_file(path);
  std::vector<std::vector<std::string>> rows;
  for (size_t start = 0; start < text.size();) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    rows.push_back(split_line(std::string_view(text).substr(start, end - start)));
    start = end + 1;
  }
  return rows;
}

void truncate_csv_rows(const std::filesystem::path& path,
                       const std::function<bool(const std::vector<std::string>& row)>& keep) {
  std::vector<std::vector<std::string>> rows = read_csv(path);
  if (rows.empty()) throw std::runtime_error(fmt::format("CSV {} has no header", path.string()));
  std::string out = join_line(rows[0]);
  for (size_t i = 1; i < rows.size(); ++i)
    if (rows[i].size() == rows[0].size() && keep(rows[i])) out += join_line(rows[i]);
  write_file_atomic(path, out);
}

}  // namespace lesson::io
