// A second thread for the independent halves of the learner's work (the actor and critic steps
// of one update, the env step beside the learners' per-step updates). Jobs run in order; the
// caller works on its own half meanwhile and then waits. Every GEMM on either thread stays
// single-threaded, so results are the same bit for bit as running both halves in turn.
// Hand-offs spin briefly before sleeping: a job every env step (~1 ms) would otherwise pay a
// futex wake-up on each side.
#pragma once

#include <atomic>
#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace lesson::concurrency {

// How long a hand-off spins before it sleeps on a futex (LESSON_SPIN_US overrides it, for the
// contention benchmark, bench/contention.py). A spin saves the wake-up where the other thread
// is about to finish; where the machine's cores are shared it burns the time that thread needs.
inline constexpr int kDefaultSpinMicroseconds = 1500;
int spin_microseconds();

class Worker {
 public:
  Worker();
  ~Worker();
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  // Queues job for the worker thread (jobs run in order; a few may wait, beyond that submit
  // blocks until one finishes).
  void submit(std::function<void()> job);
  // Waits until every submitted job has finished; rethrows the first exception one threw.
  void wait();
  // Jobs finished so far (tests check that a two-thread path really used its worker).
  uint64_t jobs_finished() const { return finished_.load(std::memory_order_acquire); }

 private:
  void loop();
  void wait_for(uint64_t finished);

  static constexpr int kSlots = 4;
  std::function<void()> jobs_[kSlots];  // job i in slot i % kSlots
  std::exception_ptr error_;
  // Jobs submitted and jobs finished; a side that finds nothing new spins, then sleeps on its
  // condition variable with its flag set, so the other side knows to notify.
  std::atomic<uint64_t> submitted_{0}, finished_{0};
  std::atomic<bool> worker_sleeping_{false}, caller_sleeping_{false}, stop_{false};
  std::mutex mu_;
  std::condition_variable worker_cv_, caller_cv_;
  std::thread thread_;
};

// A one-shot signal from one thread to another. Waits spin briefly, then sleep on the flag's
// futex (C++20 atomic wait): the other thread is ours and usually about to set it.
class Signal {
 public:
  void reset() { flag_.store(false, std::memory_order_relaxed); }
  void set() {
    flag_.store(true, std::memory_order_release);
    flag_.notify_one();
  }
  void wait() const;

 private:
  std::atomic<bool> flag_{false};
};

// A count one thread raises step by step and another waits on (the env steps of a pipelined
// interval), or aborts so that the waiter stops.
class Progress {
 public:
  void reset() { n_.store(0, std::memory_order_relaxed); }
  void publish(int n) {
    n_.store(n, std::memory_order_release);
    n_.notify_one();
  }
  void abort() { publish(kAborted); }
  // Waits until at least n are published (spinning briefly first, as Signal: a step comes
  // every ~1 ms, and a wake-up call would sit on the publisher's critical path); false if
  // aborted.
  bool wait_for(int n) const;

 private:
  static constexpr int kAborted = 1 << 30;
  std::atomic<int> n_{0};
};

// The pieces of one computation that two threads share (an update's passes): each piece runs
// once, on whichever thread takes it first, and a thread that needs its result waits for it.
// Each thread takes pieces in a topological order (dependencies first), so no wait can close a
// cycle; which thread ran a piece changes nothing in what it computes. A piece that throws
// aborts the graph: every wait then throws Aborted, and error() keeps the first exception.
class TaskGraph {
 public:
  struct Aborted : std::runtime_error {
    Aborted() : std::runtime_error("TaskGraph: aborted") {}
  };
  // Before each use, while no other thread is inside: pieces 0 .. pieces - 1, none taken.
  void reset(int pieces);
  // Runs f(id) here unless the other thread took it first (then returns at once).
  template <typename F>
  void take(int id, F&& f) {
    if (!slots_[id].taken.exchange(true, std::memory_order_acq_rel)) execute(id, f);
  }
  // Runs f(id) here: a piece only this thread runs, marked done for the other's waits.
  template <typename F>
  void run(int id, F&& f) {
    slots_[id].taken.store(true, std::memory_order_relaxed);
    execute(id, f);
  }
  // Until piece id is done; throws Aborted once the graph is aborted.
  void wait(int id) const;
  void abort();
  std::exception_ptr error() const { return error_; }

 private:
  struct Slot {
    std::atomic<bool> taken{false};
    Signal done;
  };
  template <typename F>
  void execute(int id, F& f) {
    try {
      f(id);
    } catch (const Aborted&) {
      throw;
    } catch (...) {
      if (!failed_.exchange(true)) error_ = std::current_exception();
      abort();
      throw;
    }
    slots_[id].done.set();
  }
  std::unique_ptr<Slot[]> slots_;
  int n_ = 0, capacity_ = 0;
  std::atomic<bool> aborted_{false}, failed_{false};
  std::exception_ptr error_;
};

// Runs a then b, on two threads when worker is not null (b on the worker).
void run_pair(Worker* worker, const std::function<void()>& a, const std::function<void()>& b);

}  // namespace lesson::concurrency
