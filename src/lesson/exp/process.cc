#include "lesson/exp/process.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <spawn.h>

#include "lesson/io/atomic_file.h"

#include <cstring>
#include <string_view>
#include <stdexcept>

extern char** environ;

namespace lesson::exp {

pid_t spawn(const std::filesystem::path& binary, const std::vector<std::string>& args,
            const std::filesystem::path& log, const SpawnOptions& options) {
  std::vector<char*> argv;
  std::string bin = binary.string();
  argv.push_back(bin.data());
  std::vector<std::string> copy = args;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  if (options.stdin_fd >= 0) posix_spawn_file_actions_adddup2(&actions, options.stdin_fd, 0);
  if (options.close_fd >= 0) posix_spawn_file_actions_addclose(&actions, options.close_fd);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  // The child starts with no signal blocked: a sweep spawns its runs from a thread that blocks
  // the stop signals (StopSignals), and an exec keeps the mask.
  short flags = POSIX_SPAWN_SETSIGMASK;
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);
  if (options.own_group) {
    flags |= POSIX_SPAWN_SETPGROUP;
    posix_spawnattr_setpgroup(&attr, 0);
  }
  posix_spawnattr_setflags(&attr, flags);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, bin.c_str(), &actions, &attr, argv.data(), environ);  // PATH too
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error(fmt::format("could not start {}: {}", bin, std::strerror(rc)));
  return pid;
}

std::string last_line(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) return "";
  const std::string text = io::read_file(file);
  std::string_view rest(text);
  while (!rest.empty() && (rest.back() == '\n' || rest.back() == '\r')) rest.remove_suffix(1);
  const size_t start = rest.find_last_of("\r\n");
  return std::string(start == std::string_view::npos ? rest : rest.substr(start + 1));
}

}  // namespace lesson::exp
