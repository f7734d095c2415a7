#include "lesson/exp/guard.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <fmt/format.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <pthread.h>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <optional>
#include <ctime>

#include "lesson/io/atomic_file.h"

namespace lesson::exp {
namespace {

// Why the stop signals get a thread of their own. oneDNN's JIT sgemm kernels (Debian's oneDNN;
// fixed upstream in oneDNN PR #4855, 2026) point rsp into a heap workspace while they run. A
// signal delivered to a thread inside one pushes its frame there and corrupts the heap: SIGTERM
// to `lesson train` aborted it ("corrupted size vs. prev_size", "free(): invalid pointer") in 3
// of 7 tries. So the thread that installs StopSignals blocks the stop signals, and so does every
// thread it starts later (the learners' workers, the checkpoint writer); a "lesson-signals"
// thread, which never runs a kernel, takes them with sigtimedwait. The handler stays installed
// for threads that existed before (library thread pools), whose masks we cannot change.
std::atomic<int> g_received{0};
std::atomic<int64_t> g_received_at{0};  // CLOCK_MONOTONIC nanoseconds of the first signal
constexpr int kSignals[] = {SIGINT, SIGTERM, SIGUSR1, SIGHUP};
struct sigaction g_previous[std::size(kSignals)];
bool g_installed[std::size(kSignals)] = {};
struct sigaction g_previous_xfsz;

int64_t monotonic_ns() {  // async-signal-safe
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return int64_t{t.tv_sec} * 1'000'000'000 + t.tv_nsec;
}

// The first signal asks for a graceful stop. The same signal again within the grace period is
// the same request: timeout(1) signals its child and then the child's process group, and a
// closed terminal or `kill -- -PGID` reaches the process by two paths too. A different signal,
// or the same one after the grace period, ends the process at once, as the signal's default
// action (raise() signals the calling thread, which must not block it).
void note(int sig) {
  int expected = 0;
  if (g_received.compare_exchange_strong(expected, sig)) {
    g_received_at = monotonic_ns();
    // A hung-up terminal fails every later write (EIO): the run's last messages go nowhere
    // instead of ending it before its checkpoint.
    if (sig == SIGHUP) {
      const int null = ::open("/dev/null", O_WRONLY);
      if (null >= 0) {
        if (::isatty(1)) ::dup2(null, 1);
        if (::isatty(2)) ::dup2(null, 2);
        ::close(null);
      }
    }
    return;
  }
  if (expected == sig && monotonic_ns() - g_received_at.load() < kRepeatGraceSeconds * 1'000'000'000LL) return;
  std::signal(sig, SIG_DFL);
  sigset_t one;
  sigemptyset(&one);
  sigaddset(&one, sig);
  pthread_sigmask(SIG_UNBLOCK, &one, nullptr);
  std::raise(sig);
}

}  // namespace

StopSignals::StopSignals() {
  g_received = 0;
  sigset_t set;
  sigemptyset(&set);
  for (size_t i = 0; i < std::size(kSignals); ++i) {
    struct sigaction now {};
    sigaction(kSignals[i], nullptr, &now);
    // Ignored SIGINT: a background job; ignored SIGHUP: nohup. Either stays ignored.
    if ((kSignals[i] == SIGINT || kSignals[i] == SIGHUP) && now.sa_handler == SIG_IGN) continue;
    struct sigaction sa {};
    sa.sa_handler = note;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    g_installed[i] = sigaction(kSignals[i], &sa, &g_previous[i]) == 0;
    if (g_installed[i]) sigaddset(&set, kSignals[i]);
  }
  // A write past the file-size limit (ulimit -f) then fails with EFBIG, and the checkpoint
  // writer reports it naming the file, instead of the process dying mid-write.
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGXFSZ, &ignore, &g_previous_xfsz);
  pthread_sigmask(SIG_BLOCK, &set, &previous_mask_);
  try {
    listener_ = std::thread([this, set] {
      pthread_setname_np(pthread_self(), "lesson-signals");
      const timespec tick{0, 50'000'000};  // how soon the destructor's request is seen
      while (!done_.load()) {
        const int sig = sigtimedwait(&set, nullptr, &tick);
        if (sig > 0) note(sig);
      }
    });
  } catch (...) {
    restore();
    throw;
  }
}

void StopSignals::restore() {
  for (size_t i = 0; i < std::size(kSignals); ++i)
    if (g_installed[i]) sigaction(kSignals[i], &g_previous[i], nullptr);
  sigaction(SIGXFSZ, &g_previous_xfsz, nullptr);
  // A signal still pending meets the previous disposition, as it would have without us.
  pthread_sigmask(SIG_SETMASK, &previous_mask_, nullptr);
}

StopSignals::~StopSignals() {
  done_ = true;
  listener_.join();
  restore();
}

int StopSignals::received() { return g_received.load(); }
void StopSignals::clear() {
  g_received = 0;
  g_received_at = 0;
}

std::string signal_name(int sig) {
  switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGUSR1: return "SIGUSR1";
    case SIGHUP: return "SIGHUP";
    default: return fmt::format("signal {}", sig);
  }
}

std::optional<long> run_lock_holder(const std::filesystem::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK);
  if (fd < 0) return std::nullopt;  // no lock file: nothing ever trained there
  const bool held = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  char buf[32] = {};
  const ssize_t n = held ? ::pread(fd, buf, sizeof buf - 1, 0) : 0;
  ::close(fd);  // a shared lock taken here is released with it
  if (!held) return std::nullopt;
  return n > 0 ? std::strtol(buf, nullptr, 10) : 0;
}

bool run_lock_held(const std::filesystem::path& path) { return run_lock_holder(path).has_value(); }

RunLock::RunLock(const std::filesystem::path& path) {
  const std::filesystem::path dir = path.parent_path();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd_ < 0) {
    const int err = errno;
    if (err == ELOOP) io::refuse_symlink(path);
    throw std::runtime_error(fmt::format("cannot open {}: {}", path.string(), std::strerror(err)));
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[32] = {};
    const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw std::runtime_error(fmt::format(
          "{} is in use: process {} is training in it (it holds {}); stop it first",
          dir.string(), n > 0 ? std::string(buf, strcspn(buf, "\n")) : "?", path.string()));
    throw std::runtime_error(fmt::format("cannot lock {}: {}", path.string(), std::strerror(err)));
  }
  // The pid is for a second writer's message only: the lock holds without it.
  const std::string pid = fmt::format("{}\n", ::getpid());
  if (::ftruncate(fd_, 0) == 0) (void)!::pwrite(fd_, pid.data(), pid.size(), 0);
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock
}

void check_finite(const hrl::EpisodeStats& s) {
  struct Loss {
    const char *network, *loss, *updates;
  };
  const Loss losses[] = {
      {"phi (slowness loss)", "phi_loss", "phi_updates"},
      {"low-level actor", "low_actor_loss", "low_updates"},
      {"low-level critic", "low_critic_loss", "low_updates"},
      {"high-level critic", "high_critic_loss", "high_updates"},
      {"high-level policy", "high_policy_loss", "high_updates"},
  };
  for (const Loss& l : losses) {
    const double value = s.get(l.loss), updates = s.get(l.updates);
    if (updates > 0 && !std::isfinite(value))
      throw std::runtime_error(fmt::format(
          "the {} loss became {} in episode {} (env step {}, over its {} updates that episode); "
          "stopped before the next checkpoint, the last good one is kept",
          l.network, value, s.episode, s.env_steps, updates));
  }
}

}  // namespace lesson::exp
