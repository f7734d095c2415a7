#include "lesson/io/atomic_file.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace lesson::io {
namespace {

[[noreturn]] void fail(std::string_view what, const std::filesystem::path& path, int err) {
  throw std::runtime_error(fmt::format("{} {}: {}", what, path.string(), std::strerror(err)));
}

// Writes all of `bytes`, retrying on short writes and signals. Returns 0 or an errno value.
int write_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    ssize_t n = ::write(fd, bytes.data(), bytes.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno;
    bytes.remove_prefix(static_cast<size_t>(n));
  }
  return 0;
}

// The process's umask, read once (umask() can only be read by setting it).
mode_t process_umask() {
  static const mode_t mask = [] {
    mode_t m = ::umask(022);
    ::umask(m);
    return m;
  }();
  return mask;
}

const char* file_kind(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

}  // namespace

Fd& Fd::operator=(Fd&& o) noexcept {
  if (this != &o) {
    reset();
    fd_ = o.release();
  }
  return *this;
}

void Fd::reset() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Fd open_regular(const std::filesystem::path& path) {
  Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY));
  if (fd.get() < 0) fail("cannot open", path, errno);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) fail("cannot read", path, errno);
  if (!S_ISREG(st.st_mode))
    throw std::runtime_error(
        fmt::format("cannot read {}: it is {}, not a regular file", path.string(), file_kind(st.st_mode)));
  // Back to blocking reads (O_NONBLOCK means nothing for a regular file, but say what we mean).
  ::fcntl(fd.get(), F_SETFL, ::fcntl(fd.get(), F_GETFL) & ~O_NONBLOCK);
  return fd;
}

void refuse_symlink(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_symlink(std::filesystem::symlink_status(path, ec))) return;
  const auto target = std::filesystem::read_symlink(path, ec);
  throw std::runtime_error(fmt::format(
      "{} is a symbolic link (to {}); lesson does not write through links: remove it", path.string(),
      ec ? "?" : target.string()));
}

Fd open_for_write(const std::filesystem::path& path, int flags, int mode) {
  // O_NONBLOCK: a FIFO without a reader fails at once (ENXIO) instead of blocking the open.
  Fd fd(::open(path.c_str(), flags | O_WRONLY | O_CLOEXEC | O_NOFOLLOW | O_NOCTTY | O_NONBLOCK, mode));
  if (fd.get() < 0) {
    const int err = errno;
    if (err == ELOOP) refuse_symlink(path);
    struct stat st {};
    if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
      throw std::runtime_error(
          fmt::format("cannot write {}: it is {}, not a regular file", path.string(), file_kind(st.st_mode)));
    fail("cannot open for writing", path, err);
  }
  struct stat st {};
  if (::fstat(fd.get(), &st) == 0 && !S_ISREG(st.st_mode))
    throw std::runtime_error(
        fmt::format("cannot write {}: it is {}, not a regular file", path.string(), file_kind(st.st_mode)));
  ::fcntl(fd.get(), F_SETFL, ::fcntl(fd.get(), F_GETFL) & ~O_NONBLOCK);
  return fd;
}

TempFile::TempFile(const std::filesystem::path& dir, std::string_view prefix, std::string_view suffix) {
  std::string name = (dir.empty() ? std::filesystem::path(".") : dir) / fmt::format("{}XXXXXX{}", prefix, suffix);
  // mkostemps: O_CREAT | O_EXCL under a random name, retried on a collision; never follows a link.
  int fd = ::mkostemps(name.data(), static_cast<int>(suffix.size()), O_CLOEXEC);
  if (fd < 0) fail("cannot create a temporary file in", dir.empty() ? "." : dir, errno);
  fd_ = Fd(fd);
  path_ = name;
  ::fchmod(fd, 0644 & ~process_umask());  // mkostemps makes 0600; give it a normal file's mode
}

TempFile TempFile::beside(const std::filesystem::path& target, std::string_view suffix) {
  return TempFile(target.parent_path(), "." + target.filename().string() + ".tmp.", suffix);
}

TempFile::TempFile(TempFile&& o) noexcept : path_(std::move(o.path_)), fd_(std::move(o.fd_)), done_(o.done_) {
  o.done_ = true;
}

TempFile::~TempFile() {
  if (!done_) ::unlink(path_.c_str());
}

void TempFile::write(std::string_view bytes) {
  if (int err = write_all(fd_.get(), bytes)) fail("cannot write", path_, err);
}

void TempFile::close() {
  if (fd_.get() < 0) return;
  // fsync before rename: otherwise a crash can leave the new name pointing at missing data.
  int err = ::fsync(fd_.get()) != 0 ? errno : 0;
  if (::close(fd_.release()) != 0 && !err) err = errno;
  if (err) fail("cannot write", path_, err);
}

void TempFile::commit(const std::filesystem::path& target) {
  close();
  if (::rename(path_.c_str(), target.c_str()) != 0) fail("cannot write", target, errno);
  done_ = true;
  // Make the rename itself durable. Best-effort: the data is already safe under one name or
  // the other, and some file systems refuse fsync on directories.
  std::filesystem::path dir = target.parent_path().empty() ? "." : target.parent_path();
  int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

void write_file_atomic(const std::filesystem::path& path, std::string_view bytes) {
  write_file_atomic(path, std::vector<std::string_view>{bytes});
}

void write_file_atomic(const std::filesystem::path& path,
                       const std::vector<std::string_view>& pieces) {
  try {
    TempFile tmp = TempFile::beside(path);
    for (std::string_view piece : pieces) tmp.write(piece);
    tmp.commit(path);
  } catch (const std::runtime_error& e) {
    // Name the file the caller asked for, whichever step failed.
    if (std::string_view(e.what()).find(path.string()) != std::string_view::npos) throw;
    throw std::runtime_error(fmt::format("cannot write {}: {}", path.string(), e.what()));
  }
}

std::string read_file(const std::filesystem::path& path) {
  Fd fd = open_regular(path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) fail("cannot read", path, errno);
  std::string bytes(static_cast<size_t>(st.st_size), '\0');
  size_t done = 0;
  while (done < bytes.size()) {
    ssize_t n = ::read(fd.get(), bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail("cannot read", path, errno);
    if (n == 0) throw std::runtime_error(fmt::format("cannot read {}: it shrank", path.string()));
    done += static_cast<size_t>(n);
  }
  return bytes;
}

nlohmann::json read_json_object(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) return nullptr;
  auto j = nlohmann::json::parse(read_file(path), nullptr, /*allow_exceptions=*/false);
  return j.is_object() ? j : nlohmann::json();
}

}  // namespace lesson::io
