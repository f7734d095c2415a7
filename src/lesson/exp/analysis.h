// The paper's analyses of a trained run: the slowness table (Table 1) and trajectory /
// representation pictures (Figs. 4 and 5).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "lesson/hrl/trainer.h"

namespace lesson::exp {

// Mean ||f(s) - f(s')||_2 over (s, s') pairs: the Table 1 metric of one representation.
double mean_slowness(const subgoal::Space& f,
                     const std::vector<std::pair<std::vector<float>, std::vector<float>>>& pairs);

struct SlownessRow {
  std::string representation;
  double slowness = 0;  // mean ||f(s_t) - f(s_t+1)||_2 over the sampled transitions
  std::string detail;
  // slowness over the representation's spread, sqrt(mean ||f(s) - mean f||^2) over the same
  // states: free of f's scale, so representations of different sizes compare.
  double relative = 0;
};

// Transitions from `rollouts` deterministic hard-goal rollouts of the run's final policy;
// `transitions` of them sampled (the same ones for every representation). Compared: the run's
// own subgoal space, a randomly initialised phi, k raw coordinates chosen at random and, in
// mazes, the oracle (x, y).
// The agent must have a representation (hrl::Agent::representation).
// `compared`: other runs' representations measured on the same transitions, each a row after
// the run's own (Table 1 measures NOR's f under LESSON's policy). Each must be of the same env
// and have a representation; `label` (its run directory) names it in errors and in the row.
struct ComparedRun {
  std::string label;
  const hrl::Agent* agent = nullptr;
};
std::vector<SlownessRow> slowness_table(hrl::Agent& agent, int transitions, int rollouts, uint64_t seed,
                                        const std::vector<ComparedRun>& compared = {});

// What the run's phi follows: over `states` states drawn from its replay buffer, the share of
// phi's variance (all k dimensions together) that a least-squares affine fit explains from the
// true position (x, y) jointly, and from each observation coordinate alone (best first).
struct DependenceRow {
  std::string feature;
  double r2 = 0;
};
std::vector<DependenceRow> phi_dependence(hrl::Trainer& trainer, int states, uint64_t seed);

// How much phi moves during training (HESS's stability measure): a fixed set of `states` states
// drawn from the run's replay, encoded by each of its phi snapshots (eval.phi_snapshots, in step
// order), and per snapshot the mean ||phi_k(s) - phi_k-1(s)||_2 over the set (NaN for the first),
// with that change over phi_k's spread sqrt(mean ||phi_k(s) - mean phi_k||^2) so that spaces of
// different scales compare. The trainer's phi is left at the last snapshot's weights.
struct StabilityRow {
  long env_steps = 0;
  double change = 0, spread = 0, relative = 0;
};
std::vector<StabilityRow> phi_stability(hrl::Trainer& trainer, const std::vector<std::filesystem::path>& snapshots,
                                        int states, uint64_t seed);

// The rows of several runs as one CSV (label,env_steps,change,spread,relative) and, with a png,
// one line each of the relative change against env steps (log scale; the evaluations at which
// phi did not move, as between HESS's rounds, are in the CSV and not drawn).
struct StabilityCurve {
  std::string label;
  std::vector<StabilityRow> rows;
};
std::string stability_csv(const std::vector<StabilityCurve>& curves);
// The curves of such a CSV (one per label, in file order): a kept figure redrawn without its runs.
std::vector<StabilityCurve> read_stability_csv(const std::filesystem::path& path);
void plot_stability(const std::vector<StabilityCurve>& curves, const std::filesystem::path& png,
                    const std::string& title);

// Which learned part makes a checkpoint succeed or fail: the run's agent at checkpoint `a`
// with every subset of its parts (phi, low, high) taken from checkpoint `b` instead, each
// combination evaluated by the run's protocol from the same env state (a's), `episodes`
// rollouts per goal kind (hard_only: the hard goal alone; random stays NaN). The first row is
// a itself, the last b's parts on a's env state.
struct SwapRow {
  std::vector<std::string> from_b;  // the parts taken from b
  hrl::Agent::Evaluation hard, random;
};
struct SwapTable {
  std::vector<std::string> parts;
  long a_steps = 0, b_steps = 0;  // the env steps of the two checkpoints
  std::vector<SwapRow> rows;
};
SwapTable swap_parts(const std::filesystem::path& run, const std::filesystem::path& a,
                     const std::filesystem::path& b, int episodes, bool hard_only = false);

struct VizOptions {
  std::filesystem::path out;
  int width = 1400, height = 620;
  // Draw the latent space at these checkpoints (files) instead of the final rollout only.
  std::vector<std::filesystem::path> checkpoints;
};
struct VizResult {
  bool success = false;  // the drawn hard-goal rollout reached the goal
  std::string note;      // why only the maze panel was drawn, where it was
};
// One hard-goal rollout over the maze (trajectory coloured by time, start, goal) beside the
// same rollout in the policy's 2-D representation (phi; NOR's f) with arrows from its value at
// each decision to the subgoal. With checkpoints: one latent panel per checkpoint (the policy and
// representation of that stage). Flat methods, and representations of another size, get the
// maze panel alone, and a note that says so.
VizResult draw_rollout(const std::filesystem::path& run, const VizOptions& options);

}  // namespace lesson::exp
