// A component's checkpointed state as one list of named entries, walked in either direction:
// each part writes `void state(rl::StateIo& io)` once, naming its entries in order, and the same
// function saves it (StateIo over an Archive being written) and loads it (over one being read),
// so the two directions cannot drift apart (as Stable-Baselines3's _get_torch_save_params).
// Entries are raw arrays in an io::Archive; their keys are the archive's keys, under a prefix.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "lesson/rl/adam.h"
#include "lesson/rl/params.h"
#include "lesson/util/rng.h"

namespace lesson::io {
class Archive;
}

namespace lesson::rl {

// Saving refuses state holding a NaN or an infinity (parameters, optimizer moments, buffers).
struct NonFiniteState : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Loading met a value that no saved state can hold (a damaged or crafted checkpoint).
struct CorruptState : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class StateIo {
 public:
  static StateIo saving(io::Archive& ar) { return StateIo(&ar, nullptr, "", true); }
  // Saving as `saving`, but every replay buffer as if empty (its counters 0, no rows): an
  // exported agent (exp::export_run), which evaluates, renders and is compared, but does not
  // resume training. It loads as any checkpoint.
  static StateIo saving_without_buffers(io::Archive& ar) { return StateIo(&ar, nullptr, "", false); }
  static StateIo loading(const io::Archive& ar) { return StateIo(nullptr, &ar, "", true); }

  bool loading() const { return in_ != nullptr; }
  // Whether a replay buffer walks its rows; false only while saving_without_buffers.
  bool buffers() const { return buffers_; }
  // The same walk with keys under prefix + "." (a component's own names stay short).
  StateIo scope(const std::string& prefix) const {
    return StateIo(out_, in_, key(prefix) + ".", buffers_);
  }

  void params(const std::string& name, ParamBuffer& p);  // loading refreshes its transposes
  void adam(const std::string& name, FlatAdam& adam);     // moments, step count, lr
  void rng(const std::string& name, Rng& rng);
  void floats(const std::string& name, float* data, size_t n);  // n known before the walk
  void doubles(const std::string& name, std::vector<double>& v);  // any length
  void bytes(const std::string& name, std::vector<uint8_t>& v);   // any length
  // Integers packed into one i64 entry, in order: counters(key, episode, steps, frozen).
  template <class... T>
  void counters(const std::string& name, T&... values) {
    int64_t packed[] = {static_cast<int64_t>(values)...};
    i64s(name, packed, sizeof...(T));
    if (loading()) {
      size_t i = 0;
      ((values = static_cast<T>(packed[i++])), ...);
    }
  }
  void i64s(const std::string& name, int64_t* data, size_t n);
  // The shape the state was made for, walked first so that loading a checkpoint of another
  // shape stops here: throws std::runtime_error "checkpoint was made for <what> = 29/2/8, this
  // run has ..." (what names the dims, as "obs/goal/action").
  void dims(const std::string& name, const char* what, std::initializer_list<int64_t> expected);
  // Loading: throws CorruptState naming the entry unless lo <= value <= hi (a checkpoint is
  // input, and a count read from it sizes allocations and indexes buffers). Saving: no-op.
  void check_range(const std::string& name, const char* what, int64_t value, int64_t lo,
                   int64_t hi) const;

 private:
  StateIo(io::Archive* out, const io::Archive* in, std::string prefix, bool buffers)
      : out_(out), in_(in), prefix_(std::move(prefix)), buffers_(buffers) {}
  std::string key(const std::string& name) const { return prefix_ + name; }

  io::Archive* out_;
  const io::Archive* in_;
  std::string prefix_;
  bool buffers_;
};

}  // namespace lesson::rl
