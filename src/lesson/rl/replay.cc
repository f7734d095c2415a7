#include "lesson/rl/replay.h"

#include <algorithm>
#include <stdexcept>

namespace lesson::rl {

void Episode::resize(const EpisodeLayout& l) {
  obs.assign(static_cast<size_t>(l.T + 1) * l.obs_dim, 0.f);
  ag.assign(static_cast<size_t>(l.T + 1) * l.goal_dim, 0.f);
  goal.assign(static_cast<size_t>(l.T) * l.goal_dim, 0.f);
  action.assign(static_cast<size_t>(l.T) * l.act_dim, 0.f);
  pos.assign(static_cast<size_t>(l.T + 1) * l.pos_dim, 0.f);
}

EpisodeReplay::EpisodeReplay(int capacity_episodes, EpisodeLayout layout)
    : capacity_(capacity_episodes), layout_(layout) {
  if (capacity_ < 1) throw std::invalid_argument("EpisodeReplay: capacity must be positive");
}

void EpisodeReplay::reserve_episodes(int n) {
  n = std::min(n, capacity_);
  const auto& l = layout_;
  auto grow = [n](std::vector<float>& v, size_t per_episode) {
    if (v.size() < per_episode * n) v.resize(per_episode * n);
  };
  grow(obs_, static_cast<size_t>(l.T + 1) * l.obs_dim);
  grow(ag_, static_cast<size_t>(l.T + 1) * l.goal_dim);
  grow(goal_, static_cast<size_t>(l.T) * l.goal_dim);
  grow(action_, static_cast<size_t>(l.T) * l.act_dim);
  grow(pos_, static_cast<size_t>(l.T + 1) * l.pos_dim);
}

void EpisodeReplay::store(const Episode& e) {
  const auto& l = layout_;
  if (e.obs.size() != static_cast<size_t>(l.T + 1) * l.obs_dim ||
      e.action.size() != static_cast<size_t>(l.T) * l.act_dim)
    throw std::invalid_argument("EpisodeReplay::store: episode does not match the layout");
  // Grow storage geometrically while filling up, so early training does not hold 1e6 rows.
  if (position_ >= size_ && size_ < capacity_) reserve_episodes(std::max(16, 2 * (size_ + 1)));
  auto put = [&](std::vector<float>& dst, const std::vector<float>& src) {
    std::copy(src.begin(), src.end(), dst.begin() + static_cast<size_t>(position_) * src.size());
  };
  put(obs_, e.obs);
  put(ag_, e.ag);
  put(goal_, e.goal);
  put(action_, e.action);
  put(pos_, e.pos);
  position_ = (position_ + 1) % capacity_;  // FIFO: once full, the oldest episode goes first
  size_ = std::min(size_ + 1, capacity_);
}

const float* EpisodeReplay::obs(int slot, int t) const {
  return obs_.data() + (static_cast<size_t>(slot) * (layout_.T + 1) + t) * layout_.obs_dim;
}
const float* EpisodeReplay::ag(int slot, int t) const {
  return ag_.data() + (static_cast<size_t>(slot) * (layout_.T + 1) + t) * layout_.goal_dim;
}
const float* EpisodeReplay::goal(int slot, int t) const {
  return goal_.data() + (static_cast<size_t>(slot) * layout_.T + t) * layout_.goal_dim;
}
const float* EpisodeReplay::action(int slot, int t) const {
  return action_.data() + (static_cast<size_t>(slot) * layout_.T + t) * layout_.act_dim;
}
const float* EpisodeReplay::pos(int slot, int t) const {
  return pos_.data() + (static_cast<size_t>(slot) * (layout_.T + 1) + t) * layout_.pos_dim;
}

void EpisodeReplay::sample_transitions(int batch, Rng& rng, TransitionBatch& out, int c) const {
  if (size_ == 0) throw std::logic_error("EpisodeReplay: sampling an empty buffer");
  const auto& l = layout_;
  out.obs.resize(static_cast<size_t>(batch) * l.obs_dim);
  out.next_obs.resize(static_cast<size_t>(batch) * l.obs_dim);
  out.next_ag.resize(static_cast<size_t>(batch) * l.goal_dim);
  out.goal.resize(static_cast<size_t>(batch) * l.goal_dim);
  out.action.resize(static_cast<size_t>(batch) * l.act_dim);
  out.decision_obs.resize(c > 0 ? out.obs.size() : 0);
  out.decision_ag.resize(c > 0 ? out.goal.size() : 0);
  for (int i = 0; i < batch; ++i) {
    const int slot = static_cast<int>(rng.below(size_));
    const int t = static_cast<int>(rng.below(l.T));
    if (c > 0) {
      const int t0 = t / c * c;
      std::copy_n(obs(slot, t0), l.obs_dim, out.decision_obs.begin() + i * l.obs_dim);
      std::copy_n(ag(slot, t0), l.goal_dim, out.decision_ag.begin() + i * l.goal_dim);
    }
    std::copy_n(obs(slot, t), l.obs_dim, out.obs.begin() + i * l.obs_dim);
    std::copy_n(obs(slot, t + 1), l.obs_dim, out.next_obs.begin() + i * l.obs_dim);
    std::copy_n(ag(slot, t + 1), l.goal_dim, out.next_ag.begin() + i * l.goal_dim);
    std::copy_n(goal(slot, t), l.goal_dim, out.goal.begin() + i * l.goal_dim);
    std::copy_n(action(slot, t), l.act_dim, out.action.begin() + i * l.act_dim);
  }
}

void EpisodeReplay::sample_triplets(int batch, int c, Rng& rng, TripletBatch& out) const {
  if (size_ == 0) throw std::logic_error("EpisodeReplay: sampling an empty buffer");
  const auto& l = layout_;
  if (c < 1 || c >= l.T) throw std::invalid_argument("sample_triplets: need 1 <= c < T");
  out.anchor.resize(static_cast<size_t>(batch) * l.obs_dim);
  out.positive.resize(out.anchor.size());
  out.negative.resize(out.anchor.size());
  for (int i = 0; i < batch; ++i) {
    const int slot = static_cast<int>(rng.below(size_));
    const int t = static_cast<int>(rng.below(l.T - c));
    std::copy_n(obs(slot, t), l.obs_dim, out.anchor.begin() + i * l.obs_dim);
    std::copy_n(obs(slot, t + 1), l.obs_dim, out.positive.begin() + i * l.obs_dim);
    std::copy_n(obs(slot, t + c), l.obs_dim, out.negative.begin() + i * l.obs_dim);
  }
}

void EpisodeReplay::restore_counters(int size, int position) {
  if (size < 0 || size > capacity_ || position < 0 || position >= capacity_)
    throw std::invalid_argument("EpisodeReplay: counters out of range");
  size_ = size;
  position_ = position;
}

void EpisodeReplay::state(StateIo& io) {
  const bool rows = io.loading() || !io.exported();
  int64_t size = rows ? size_ : 0, position = rows ? position_ : 0;
  io.counters("counters", size, position);
  io.check_range("counters", "the episode count", size, 0, capacity_);
  // Until the buffer is full, the next write goes right after the last one.
  io.check_range("counters", "the write position", position, size < capacity_ ? size : 0,
                 size < capacity_ ? size : capacity_ - 1);
  if (io.loading()) {
    reserve_episodes(static_cast<int>(size));
    restore_counters(static_cast<int>(size), static_cast<int>(position));
  }
  const auto& l = layout_;
  const size_t n = static_cast<size_t>(size);
  io.floats("obs", obs_.data(), n * (l.T + 1) * l.obs_dim);
  io.floats("ag", ag_.data(), n * (l.T + 1) * l.goal_dim);
  io.floats("goal", goal_.data(), n * l.T * l.goal_dim);
  io.floats("action", action_.data(), n * l.T * l.act_dim);
  io.floats("pos", pos_.data(), n * (l.T + 1) * l.pos_dim);
}

RowRing::RowRing(int capacity, int width) : capacity_(capacity), width_(width) {
  if (capacity_ < 1) throw std::invalid_argument("RowRing: capacity must be positive");
}

float* RowRing::push() {
  const size_t need = static_cast<size_t>(position_ + 1) * width_;
  if (data_.size() < need) data_.resize(std::min<size_t>(std::max(need, 2 * data_.size()),
                                                         static_cast<size_t>(capacity_) * width_));
  float* row = data_.data() + static_cast<size_t>(position_) * width_;
  position_ = (position_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
  return row;
}

void RowRing::sample(int batch, Rng& rng, std::vector<int>& picked, SampleOrder order) const {
  if (batch > size_) throw std::logic_error("replay: batch larger than the buffer");
  // Floyd's algorithm: `batch` distinct indices, uniform without replacement.
  picked.clear();
  picked.reserve(batch);
  for (int j = size_ - batch; j < size_; ++j) {
    const int r = static_cast<int>(rng.below(j + 1));
    if (std::find(picked.begin(), picked.end(), r) == picked.end()) picked.push_back(r);
    else picked.push_back(j);
  }
  if (order == SampleOrder::kShuffled)  // Fisher-Yates
    for (int i = batch - 1; i > 0; --i) std::swap(picked[i], picked[rng.below(static_cast<uint64_t>(i) + 1)]);
}

void RowRing::restore_counters(int size, int position) {
  if (size < 0 || size > capacity_ || position < 0 || position >= capacity_)
    throw std::invalid_argument("replay: counters out of range");
  size_ = size;
  position_ = position;
  data_.resize(static_cast<size_t>(size) * width_);
}

void RowRing::state(StateIo& io) {
  const bool rows = io.loading() || !io.exported();
  int64_t size = rows ? size_ : 0, position = rows ? position_ : 0;
  io.counters("counters", size, position);
  io.check_range("counters", "the transition count", size, 0, capacity_);
  // Until the buffer is full, the next write goes right after the last one.
  io.check_range("counters", "the write position", position, size < capacity_ ? size : 0,
                 size < capacity_ ? size : capacity_ - 1);
  if (io.loading()) restore_counters(static_cast<int>(size), static_cast<int>(position));
  io.floats("data", data_.data(), static_cast<size_t>(size) * width_);
}

TransitionReplay::TransitionReplay(int capacity, int obs_dim, int act_dim)
    : obs_dim_(obs_dim), act_dim_(act_dim), rows_(capacity, 2 * obs_dim + act_dim + 2) {}

void TransitionReplay::push(std::span<const float> obs, std::span<const float> action,
                            float reward, std::span<const float> next_obs, float mask) {
  float* row = rows_.push();
  row = std::copy(obs.begin(), obs.end(), row);
  row = std::copy(action.begin(), action.end(), row);
  *row++ = reward;
  row = std::copy(next_obs.begin(), next_obs.end(), row);
  *row = mask;
}

void TransitionReplay::sample(int batch, Rng& rng, Batch& out, SampleOrder order) const {
  std::vector<int> picked;
  rows_.sample(batch, rng, picked, order);
  gather(picked, out);
}

void TransitionReplay::recent(int n, Batch& out) const {
  const int size = rows_.size();
  n = std::min(n, size);
  // The ring's next slot is the oldest row once full, one past the newest before.
  std::vector<int> rows(n);
  for (int k = 0; k < n; ++k) rows[k] = ((rows_.position() - n + k) % size + size) % size;
  gather(rows, out);
}

void TransitionReplay::gather(const std::vector<int>& picked, Batch& out) const {
  const int batch = static_cast<int>(picked.size());
  out.obs.resize(static_cast<size_t>(batch) * obs_dim_);
  out.action.resize(static_cast<size_t>(batch) * act_dim_);
  out.reward.resize(batch);
  out.next_obs.resize(static_cast<size_t>(batch) * obs_dim_);
  out.mask.resize(batch);
  for (int i = 0; i < batch; ++i) {
    const float* row = rows_.row(picked[i]);
    std::copy_n(row, obs_dim_, out.obs.begin() + i * obs_dim_);
    row += obs_dim_;
    std::copy_n(row, act_dim_, out.action.begin() + i * act_dim_);
    row += act_dim_;
    out.reward[i] = *row++;
    std::copy_n(row, obs_dim_, out.next_obs.begin() + i * obs_dim_);
    row += obs_dim_;
    out.mask[i] = *row;
  }
}

}  // namespace lesson::rl
