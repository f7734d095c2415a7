// A one-line training progress report:
//   steps 125000/1000000 (12.5%)  412 steps/s  ETA 35m24s  hard success 0.30
// On a terminal the line is rewritten in place; in a log file (not a TTY) full lines are
// printed, rarely enough not to flood it.
#pragma once

#include <chrono>
#include <cstdio>
#include <optional>
#include <string>

namespace lesson::io {

class ProgressLine {
 public:
  // Writes to `out`, rewriting in place if it is a terminal.
  explicit ProgressLine(std::FILE* out = stderr);
  // The same with the terminal decision made by the caller (tests, forced modes).
  ProgressLine(std::FILE* out, bool tty);
  ~ProgressLine() { finish(); }
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  // Records the latest state and prints it unless the last print was recent: at most every
  // 0.5 s on a terminal, every 30 s otherwise. last_hard_success is NaN until measured.
  void update(long env_steps, long total_steps, double steps_per_s, double last_hard_success);
  // Prints the latest state if it was held back, and ends the terminal line.
  void finish();

 private:
  using Clock = std::chrono::steady_clock;
  void print(const std::string& line, Clock::time_point now);

  std::FILE* out_;
  bool tty_;
  std::optional<Clock::time_point> last_print_;
  std::string held_;  // the latest line, if not printed yet
  size_t width_ = 0;  // length of the line now on the terminal, 0 if none
};

// The line ProgressLine prints (ETA "--" while the speed is unknown).
std::string format_progress(long env_steps, long total_steps, double steps_per_s,
                            double last_hard_success);

// "12s", "35m24s", "1h02m" (rounded to the second, seconds dropped past an hour);
// "--" for a negative or non-finite time.
std::string format_eta(double seconds);

}  // namespace lesson::io
