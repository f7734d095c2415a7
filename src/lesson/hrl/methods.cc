#include "lesson/hrl/methods.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "lesson/subgoal/fixed_features.h"
#include "lesson/subgoal/hess_explore.h"
#include "lesson/subgoal/hess_phi.h"
#include "lesson/subgoal/random_bit.h"
#include "lesson/subgoal/slowness.h"

namespace lesson::hrl {
namespace {

std::unique_ptr<subgoal::Space> lesson_space(const TrainConfig& c, int obs_dim, Rng& init_rng) {
  subgoal::SlownessConfig s = c.phi.slowness;
  s.c = c.high.c;  // the negative is s_{t+c}
  auto space = std::make_unique<subgoal::Slowness>(obs_dim, s, init_rng);
  space->use_onednn(c.run.onednn);
  space->use_raw(c.run.raw_passes);
  return space;
}

std::unique_ptr<subgoal::Space> oracle_space(const TrainConfig& c, int obs_dim, Rng&) {
  if (c.run.env == "nchain" || c.run.env.ends_with("-img"))
    throw ConfigError(fmt::format(
        "phi.method = oracle needs the robot's x, y in the observation; {} does not have them",
        c.run.env));
  return std::make_unique<subgoal::FixedFeatures>("oracle", obs_dim, std::vector<int>{0, 1}, /*world_position=*/true);
}

std::unique_ptr<subgoal::Space> hess_space(const TrainConfig& c, int obs_dim, Rng& init_rng) {
  subgoal::SlownessConfig s = c.phi.slowness;
  s.c = c.high.c;
  auto space = std::make_unique<subgoal::StablePhi>(obs_dim, s, c.section<subgoal::hess::HessConfig>(), c.phi.start_episode, init_rng);
  space->use_onednn(c.run.onednn);
  space->use_raw(c.run.raw_passes);
  return space;
}

std::unique_ptr<subgoal::Exploration> hess_exploration(const TrainConfig& c) {
  const auto& hess = c.section<subgoal::hess::HessConfig>();
  if (!hess.active) return nullptr;
  return std::make_unique<subgoal::CountExploration>(hess, c.high.c);
}

// How HESS's scripts run the maze tasks (docs/notes/hess-reference.md, section 4): c = 50 and
// +-20 (its argument defaults are 20 and 10), the fixed hard goal in training too ("single
// goal"), SUBGOAL_RANGE 1000, the reference's stored phi values, early stopping on (0.9 over
// the last 5 evaluations; by time only after 10 000 episodes).
const std::vector<std::pair<std::string, std::string>> kHessDefaults{
    {"high.c", "50"},           {"high.abs_range", "20"},          {"high.subgoal_clip", "1000"},
    {"env.goal_mode", "eval"},  {"low.fresh_phi", "false"},        {"eval.early_stop", "true"},
    {"eval.early_stop_episode", "10000"}};

const Method kMethods[] = {
    {"lesson", "LESSON: phi learned with the slowness objective (algorithm.md 2.7)", lesson_space},
    {"hess",
     "HESS: LESSON's phi trained in rounds with a stability term and prioritised batches, and count-based "
     "subgoals (Li et al., ICLR 2022; hess.* keys)",
     hess_space, hess_exploration, kHessDefaults, {section_type<subgoal::hess::HessConfig>()}},
    {"oracle", "the robot's (x, y) as the subgoal space (the paper's Oracle)", oracle_space},
    {"lowest-bit", "NChain: the observation's lowest bit (algorithm.md 4.3)",
     [](const TrainConfig&, int obs_dim, Rng&) -> std::unique_ptr<subgoal::Space> {
       return std::make_unique<subgoal::FixedFeatures>("lowest-bit", obs_dim, std::vector<int>{0});
     }},
    {"random-bit", "NChain: one observation bit drawn once per run (algorithm.md 4.3)",
     [](const TrainConfig&, int obs_dim, Rng& init_rng) {
       return subgoal::make_random_bit(obs_dim, init_rng);
     }},
};

}  // namespace

std::span<const Method> methods() { return kMethods; }

std::vector<std::string> method_names() {
  std::vector<std::string> names;
  for (const Method& m : kMethods) names.emplace_back(m.name);
  return names;
}

const Method& find_method(std::string_view name) {
  for (const Method& m : kMethods)
    if (m.name == name) return m;
  throw ConfigError(fmt::format("unknown method '{}'; valid: {}", name,
                                fmt::join(method_names(), ", ")));
}

}  // namespace lesson::hrl
