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
  static StateIo saving(io::Archive& ar) { return StateIo(&ar, nullptr, "", false); }
  // An export (exp::export_run): the state an agent needs to act, to be measured and to be
  // transferred from, and no more. Every entry keeps its key, but the replay buffers are saved as
  // empty (counters 0, no rows), and Adam's moments and the target networks as empty entries.
  // Loading one (`loading` recognizes it by kExportKey) zeroes the moments and sets each target
  // to its online network. An export does not resume a run (exp::train_run refuses it).
  static StateIo exporting(io::Archive& ar);
  static StateIo loading(const io::Archive& ar);
  static constexpr const char* kExportKey = "state.export";

  bool loading() const { return in_ != nullptr; }
  // Saving an export or loading one.
  bool exported() const { return export_; }
  // The same walk with keys under prefix + "." (a component's own names stay short).
  StateIo scope(const std::string& prefix) const {
    return StateIo(out_, in_, key(prefix) + ".", export_);
  }

  void params(const std::string& name, ParamBuffer& p);  // loading refreshes its transposes
  // A target network, walked after its online network: an export leaves it out, and loading
  // an export copies `online` into it.
  void target(const std::string& name, ParamBuffer& target, const ParamBuffer& online);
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
  StateIo(io::Archive* out, const io::Archive* in, std::string prefix, bool exported)
      : out_(out), in_(in), prefix_(std::move(prefix)), export_(exported) {}
  std::string key(const std::string& name) const { return prefix_ + name; }

  io::Archive* out_;
  const io::Archive* in_;
  std::string prefix_;
  bool export_;
};

}  // namespace lesson::rl
