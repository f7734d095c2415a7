#include "lesson/rl/worker.h"

#include <dlfcn.h>
#include <xmmintrin.h>

namespace lesson::rl {
namespace {
// The thread's own settings, as configure_threads makes them on the main thread: flush
// denormals to zero (MXCSR is per thread) and one OpenMP thread for oneDNN's sgemm.
void configure_this_thread() {
  _mm_setcsr(_mm_getcsr() | 0x8040);  // FTZ | DAZ
  using SetThreads = void (*)(int);
  if (auto* f = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"))) f(1);
}
}  // namespace

Worker::Worker() : thread_([this] { loop(); }) {}

Worker::~Worker() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void Worker::loop() {
  configure_this_thread();
  std::unique_lock lock(mu_);
  while (true) {
    cv_.wait(lock, [this] { return has_job_ || stop_; });
    if (stop_) return;
    std::function<void()> job = std::move(job_);
    has_job_ = false;
    lock.unlock();
    std::exception_ptr error;
    try {
      job();
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    error_ = error;
    busy_ = false;
    cv_.notify_all();
  }
}

void Worker::submit(std::function<void()> job) {
  wait();
  {
    std::lock_guard lock(mu_);
    job_ = std::move(job);
    has_job_ = true;
    busy_ = true;
  }
  cv_.notify_all();
}

void Worker::wait() {
  std::unique_lock lock(mu_);
  cv_.wait(lock, [this] { return !busy_; });
  if (error_) {
    std::exception_ptr e = error_;
    error_ = nullptr;
    std::rethrow_exception(e);
  }
}

void run_pair(Worker* worker, const std::function<void()>& a, const std::function<void()>& b) {
  if (worker == nullptr) {
    a();
    b();
    return;
  }
  worker->submit(b);
  try {
    a();
  } catch (...) {
    try {
      worker->wait();
    } catch (...) {
    }
    throw;
  }
  worker->wait();
}

}  // namespace lesson::rl
