#include "lesson/io/progress.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace lesson::io {

ProgressLine::ProgressLine(std::FILE* out) : ProgressLine(out, ::isatty(::fileno(out)) != 0) {}

ProgressLine::ProgressLine(std::FILE* out, bool tty) : out_(out), tty_(tty) {}

void ProgressLine::update(long env_steps, long total_steps, double steps_per_s,
                          double last_hard_success) {
  std::string line = format_progress(env_steps, total_steps, steps_per_s, last_hard_success);
  Clock::time_point now = Clock::now();
  auto interval = tty_ ? std::chrono::milliseconds(500) : std::chrono::milliseconds(30000);
  if (last_print_ && now - *last_print_ < interval) {
    held_ = std::move(line);
    return;
  }
  print(line, now);
}

void ProgressLine::finish() {
  if (!held_.empty()) print(held_, Clock::now());
  if (width_ > 0) std::fputc('\n', out_);
  width_ = 0;
  std::fflush(out_);
}

void ProgressLine::print(const std::string& line, Clock::time_point now) {
  if (tty_) {
    // Padded to the previous width so that a shorter line blanks out the longer one's tail.
    fmt::print(out_, "\r{:<{}}", line, width_);
    width_ = line.size();
  } else {
    fmt::print(out_, "{}\n", line);
  }
  std::fflush(out_);
  held_.clear();
  last_print_ = now;
}

std::string format_progress(long env_steps, long total_steps, double steps_per_s,
                            double last_hard_success) {
  double percent = total_steps > 0 ? 100.0 * static_cast<double>(env_steps) / total_steps : 0.0;
  double eta = steps_per_s > 0
                   ? static_cast<double>(std::max(0L, total_steps - env_steps)) / steps_per_s
                   : NAN;
  std::string line = fmt::format("steps {}/{} ({:.1f}%)  {:.0f} steps/s  ETA {}", env_steps,
                                 total_steps, percent, steps_per_s, format_eta(eta));
  if (!std::isnan(last_hard_success))
    line += fmt::format("  hard success {:.2f}", last_hard_success);
  return line;
}

std::string format_eta(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--";
  // Capped (at a million hours) so that the estimate of a stalled start stays in range.
  long s = std::lround(std::min(seconds, 3.6e9));
  if (s < 60) return fmt::format("{}s", s);
  if (s < 3600) return fmt::format("{}m{:02}s", s / 60, s % 60);
  return fmt::format("{}h{:02}m", s / 3600, s % 3600 / 60);
}

}  // namespace lesson::io
