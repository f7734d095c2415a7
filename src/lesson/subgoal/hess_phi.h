// HESS's phi (docs/notes/hess-reference.md, section 1): LESSON's network and triplet loss,
// trained in rounds between episodes rather than one step per env step. After every
// hess.round_every-th episode (past phi.start_episode) a round takes hess.round_steps Adam steps,
// each on phi.batch triplets (s_t, s_t+1, s_t+c), t in [0, T - c], plus phi.batch stability
// states s whose phi is held near phi_old(s), phi as the previous round left it (weight
// stable_coefficient). With hess.prioritized the triplets come from the positions with the
// highest last triplet loss and the stability states from all but the lowest (round_positions),
// each position's loss being refreshed whenever a round draws it.
#pragma once

#include <vector>

#include "lesson/subgoal/hess.h"
#include "lesson/subgoal/slowness.h"

namespace lesson::subgoal {

class StablePhi final : public Space {
 public:
  StablePhi(int obs_dim, const SlownessConfig& slowness, const hess::HessConfig& config, int start_episode,
            Rng& init_rng);
  std::string name() const override { return "hess"; }
  int dim() const override { return net_.dim(); }
  void encode(const float* obs, int n, float* out) const override { net_.encode(obs, n, out); }
  bool learnable() const override { return true; }
  bool learns_per_step() const override { return false; }
  std::optional<UpdateStats> learn_after_episode(const rl::EpisodeReplay& replay, long episode, Rng& rng) override;
  // phi_stable: the stability term (unweighted) over the round's steps.
  io::LogColumns log_columns() const override { return {{"phi_stable"}}; }
  void record_update(io::Record& row, const UpdateStats& update, double seen) const override {
    row.average("phi_stable", update.stable, seen);
  }
  // One step's multiply-adds: the triplet's three passes plus the stability states'.
  int64_t macs_per_update() const override { return net_.macs_per_update() * 4 / 3; }
  void state(rl::StateIo& io) override;
  void load_transfer(rl::StateIo& io) override { net_.load_transfer(io); }

  void use_onednn(bool on) { net_.use_onednn(on); }
  void use_raw(bool on) { net_.use_raw(on); }
  // Each stored position's last triplet loss, slot-major (T - c + 1 per episode slot; 1 until drawn).
  const std::vector<float>& priorities() const { return priority_; }

 private:
  // The positions (slot, t) of the stored episodes, numbered slot * positions + t.
  int positions_per_episode(const rl::EpisodeReplay& replay) const;

  Slowness net_;
  hess::HessConfig config_;
  int c_, start_episode_;
  std::vector<float> priority_;
  // Round scratch.
  rl::EpisodeReplay::TripletBatch triplets_;
  std::vector<float> old_phi_, stable_obs_, stable_target_, losses_;
  std::vector<size_t> drawn_;
};

}  // namespace lesson::subgoal
