// Whole-file reads and crash-safe whole-file writes: a reader sees either the old file or the
// complete new one, never a partly written file (checkpoints, configs, rewritten CSVs).
//
// No writer here follows a symbolic link or reuses a name that already exists. Temporary files
// get unpredictable names and are created with O_EXCL (which refuses any existing path, a
// link included); files written in place (logs that grow) are opened with O_NOFOLLOW. So a
// link planted in a run directory, or beside a figure, cannot redirect a write to a file
// elsewhere on the machine. Readers refuse anything that is not a regular file (a FIFO or a
// device would block them or never end) before they read a byte.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace lesson::io {

// An owned file descriptor, closed on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() { reset(); }
  int get() const { return fd_; }
  int release() {
    int fd = fd_;
    fd_ = -1;
    return fd;
  }
  void reset();

 private:
  int fd_ = -1;
};

// Opens an existing regular file for reading. A FIFO, device, socket or directory is refused
// with an error naming `path` (opened with O_NONBLOCK, so that even a FIFO's open returns).
Fd open_regular(const std::filesystem::path& path);

// Opens `path` for writing (`flags`: O_APPEND or O_TRUNC, O_CREAT, ...; O_WRONLY, O_CLOEXEC and
// O_NOFOLLOW are added), refusing a symbolic link with an error that says so.
Fd open_for_write(const std::filesystem::path& path, int flags, int mode = 0644);

// Throws, naming `path` and what it points at, if `path` is a symbolic link.
void refuse_symlink(const std::filesystem::path& path);

// A new, empty file under a name that did not exist: "<dir>/<prefix>XXXXXX<suffix>" with six
// random characters, created with O_EXCL and mode 0644 (less the umask). It is removed on
// destruction unless commit() has renamed it into place.
class TempFile {
 public:
  TempFile(const std::filesystem::path& dir, std::string_view prefix, std::string_view suffix = "");
  // Beside `target`, named after it, for a later commit(target).
  static TempFile beside(const std::filesystem::path& target, std::string_view suffix = "");
  TempFile(TempFile&&) noexcept;
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile();

  const std::filesystem::path& path() const { return path_; }
  int fd() const { return fd_.get(); }
  void write(std::string_view bytes);
  // fsyncs and closes the descriptor (another program may then fill the file by its name).
  void close();
  // Renames the file over `target` (after close()), then syncs the directory: the rename is
  // atomic, and replaces a link at `target` rather than writing through it.
  void commit(const std::filesystem::path& target);

 private:
  std::filesystem::path path_;
  Fd fd_;
  bool done_ = false;
};

// Writes `bytes` to a fresh temporary file beside `path`, fsyncs it, then renames it over
// `path`. Throws std::runtime_error naming `path` on any failure (the temporary is removed).
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

// The same for a file made of several pieces written back to back, so that large blobs
// (checkpoints) are written where they lie instead of being copied into one buffer first.
void write_file_atomic(const std::filesystem::path& path,
                       const std::vector<std::string_view>& pieces);

// The whole file's bytes. Throws std::runtime_error naming `path` if it cannot be read or is
// not a regular file.
std::string read_file(const std::filesystem::path& path);

// A JSON file a run may hold (summary.json, transfer.json): its object, or null where the file
// is absent or not a JSON object (for files whose absence or damage is not an error). Throws, as
// read_file does, where the file is there but cannot be read.
nlohmann::json read_json_object(const std::filesystem::path& path);

}  // namespace lesson::io
