// Replay memories (algorithm.md 2.5-2.7).
//   EpisodeReplay: the low-level buffer, whole episodes of fixed length T, FIFO by episode. It
//     also serves the representation's triplets.
//   TransitionReplay: the high-level buffer, a ring of transitions sampled without replacement.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "lesson/rl/state.h"
#include "lesson/util/rng.h"

namespace lesson::rl {

struct EpisodeLayout {
  int T = 0;  // steps per episode
  int obs_dim = 0, goal_dim = 0, act_dim = 0;
  int pos_dim = 0;  // true robot position, stored for analyses only (Quirk A12)
};

// One episode as collected: obs and ag have T + 1 rows, goal and action T rows.
struct Episode {
  std::vector<float> obs, ag, goal, action, pos;
  void resize(const EpisodeLayout& l);
};

class EpisodeReplay {
 public:
  EpisodeReplay(int capacity_episodes, EpisodeLayout layout);

  void store(const Episode& episode);
  int size() const { return size_; }
  int capacity() const { return capacity_; }
  int position() const { return position_; }  // next slot to write (the oldest once full)
  const EpisodeLayout& layout() const { return layout_; }

  // One low-level transition per row: s_t, s_{t+1}, ag_{t+1}, g_t, a_t, with the episode
  // uniform among the stored ones and t uniform in [0, T). With c > 0 each row also carries
  // its interval's decision step t0 = c * floor(t / c): s_t0 and ag_t0 (for refreshing the
  // subgoal with the current phi); the draws are the same either way.
  struct TransitionBatch {
    std::vector<float> obs, next_obs, next_ag, goal, action;
    std::vector<float> decision_obs, decision_ag;  // filled only when c > 0
  };
  void sample_transitions(int batch, Rng& rng, TransitionBatch& out, int c = 0) const;

  // Triplets from one episode each: anchor s_t, positive s_{t+1}, negative s_{t+c}, with
  // t uniform in [0, T - c) (algorithm.md 2.7).
  struct TripletBatch {
    std::vector<float> anchor, positive, negative;
  };
  void sample_triplets(int batch, int c, Rng& rng, TripletBatch& out) const;

  // Direct access to a stored episode's rows (slot in [0, size)).
  const float* obs(int slot, int t) const;
  const float* ag(int slot, int t) const;
  const float* goal(int slot, int t) const;
  const float* action(int slot, int t) const;
  const float* pos(int slot, int t) const;

  // Checkpoint (state.h): the counters and the stored episodes only.
  void state(StateIo& io);

 private:
  void restore_counters(int size, int position);
  // Makes room for n stored episodes (storage grows with the buffer, up to capacity).
  void reserve_episodes(int n);

  int capacity_;
  EpisodeLayout layout_;
  int size_ = 0, position_ = 0;
  std::vector<float> obs_, ag_, goal_, action_, pos_;
};

// A FIFO ring of fixed-width float rows, its storage grown on demand up to capacity, sampled
// without replacement: the storage under TransitionReplay, and under buffers whose rows hold
// more than one transition (NOR's meta-transitions).
enum class SampleOrder { kFloyd, kShuffled };

class RowRing {
 public:
  RowRing(int capacity, int width);
  // Appends a row (overwriting the oldest once full); returns where to write its width floats.
  float* push();
  const float* row(int i) const { return data_.data() + static_cast<size_t>(i) * width_; }
  int size() const { return size_; }
  int position() const { return position_; }
  int width() const { return width_; }
  // `batch` distinct row indices, a uniform random set (Floyd's algorithm). In kFloyd order a
  // collision appends the loop index itself, so while the ring holds few rows more than the batch,
  // neighbouring positions are often neighbouring (consecutive) rows: 24% of them at 150 rows for
  // a batch of 100. Losses that pair row b with another row of the same batch (NOR's shift-by-one
  // negatives, EMI's rotated marginals) need kShuffled, which permutes the set uniformly.
  void sample(int batch, Rng& rng, std::vector<int>& out, SampleOrder order = SampleOrder::kFloyd) const;
  // Checkpoint: the counters and the stored rows.
  void state(StateIo& io);

 private:
  void restore_counters(int size, int position);

  int capacity_, width_;
  int size_ = 0, position_ = 0;
  std::vector<float> data_;
};

class TransitionReplay {
 public:
  TransitionReplay(int capacity, int obs_dim, int act_dim);

  void push(std::span<const float> obs, std::span<const float> action, float reward,
            std::span<const float> next_obs, float mask);
  int size() const { return rows_.size(); }
  int position() const { return rows_.position(); }

  struct Batch {
    std::vector<float> obs, action, reward, next_obs, mask;
  };
  // `batch` distinct transitions, a uniform random set; `order` as RowRing::sample.
  void sample(int batch, Rng& rng, Batch& out, SampleOrder order = SampleOrder::kFloyd) const;
  // The n most recent transitions (all, when fewer are stored), oldest first (DCO's window for
  // its eigenfunctions).
  void recent(int n, Batch& out) const;

  // Checkpoint (state.h): the counters and the stored rows only.
  void state(StateIo& io) { rows_.state(io); }

 private:
  void gather(const std::vector<int>& rows, Batch& out) const;

  int obs_dim_, act_dim_;
  RowRing rows_;  // rows of [obs, action, reward, next_obs, mask]
};

}  // namespace lesson::rl
