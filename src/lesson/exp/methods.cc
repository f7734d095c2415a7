#include "lesson/exp/methods.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>

#include "lesson/baselines/dco.h"
#include "lesson/baselines/dco_config.h"
#include "lesson/baselines/emi_config.h"
#include "lesson/baselines/flat_sac_config.h"
#include "lesson/baselines/nor_config.h"
#include "lesson/baselines/emi.h"
#include "lesson/baselines/flat_sac.h"
#include "lesson/baselines/nor.h"
#include "lesson/hrl/methods.h"
#include "lesson/hrl/trainer.h"

namespace lesson::exp {
namespace {

struct Baseline {
  const char* name;
  const char* summary;
  std::unique_ptr<hrl::Agent> (*make)(const hrl::TrainConfig& config);
  std::vector<std::pair<std::string, std::string>> defaults;
  MemoryEstimate (*memory)(const hrl::TrainConfig& config, const envs::EnvSpec& env);
  std::vector<SectionType> sections;  // its config sections, in the order config.toml lists them
};

// Quirk E2 belongs to LESSON's agent, which copies the Point's action into its replay after
// the env has scaled it in place. A flat SAC learner that stored that copy would train its
// critic on (s, 0.2 a0, a1) and ask it about (s, a0, a1), whose a0 it has hardly seen: under
// EMI's action-dependent bonus the critic then diverges (docs/results.md, "EMI's divergence:
// Quirk E2"). The flat learners store the action they took.
const std::vector<std::pair<std::string, std::string>> kFlatDefaults{
    {"env.point_scale_stored_action", "false"}};

const Baseline kBaselines[] = {
    {"sac", "flat goal-conditioned SAC on s + G, no hierarchy (baselines.md 1; flat.* keys)",
     [](const hrl::TrainConfig& c) -> std::unique_ptr<hrl::Agent> {
       return std::make_unique<baselines::FlatSac>(c);
     },
     kFlatDefaults, &baselines::FlatSac::memory_estimate, {section_type<baselines::FlatConfig>()}},
    {"emi",
     "EMI on flat SAC: an embedding model's prediction error as an intrinsic reward (baselines.md "
     "5.4; flat.* and emi.* keys)",
     [](const hrl::TrainConfig& c) -> std::unique_ptr<hrl::Agent> {
       return std::make_unique<baselines::FlatSac>(c, &baselines::make_emi);
     },
     kFlatDefaults,
     [](const hrl::TrainConfig& c, const envs::EnvSpec& env) {
       MemoryEstimate e = baselines::FlatSac::memory_estimate(c, env);
       e.add(baselines::Emi::memory_estimate(c, env));
       return e;
     },
     {section_type<baselines::FlatConfig>(), section_type<baselines::EmiConfig>()}},
    {"nor",
     "NOR: efficient-hrl's TD3 hierarchy with goals relative to a learned f(s), c = 10 (baselines.md "
     "3.7; nor.* keys)",
     [](const hrl::TrainConfig& c) -> std::unique_ptr<hrl::Agent> { return std::make_unique<baselines::Nor>(c); },
     {},  // efficient-hrl's Point stores the action as taken: NOR never applied E2
     &baselines::Nor::memory_estimate, {section_type<baselines::NorConfig>()}},
    {"dco",
     "online DCO: a DQN over the primitive flat SAC and covering options that descend learned Laplacian "
     "eigenfunctions (baselines.md 4.5; flat.* and dco.* keys)",
     [](const hrl::TrainConfig& c) -> std::unique_ptr<hrl::Agent> { return std::make_unique<baselines::Dco>(c); },
     kFlatDefaults,
     [](const hrl::TrainConfig& c, const envs::EnvSpec& env) {
       MemoryEstimate e = baselines::FlatSac::memory_estimate(c, env);  // the primitive option
       e.add(baselines::Dco::memory_estimate(c, env));
       return e;
     },
     {section_type<baselines::FlatConfig>(), section_type<baselines::DcoConfig>()}},
};

}  // namespace

std::span<const SectionType> method_sections() {
  // Each entry's sections, the baselines' first, each prefix once (flat.* is three methods').
  static const std::vector<SectionType> sections = [] {
    std::vector<SectionType> all;
    auto add = [&](const std::vector<SectionType>& of) {
      for (const SectionType& t : of)
        if (std::none_of(all.begin(), all.end(), [&](const SectionType& have) { return have.prefix == t.prefix; }))
          all.push_back(t);
    };
    for (const Baseline& b : kBaselines) add(b.sections);
    for (const hrl::Method& m : hrl::methods()) add(m.sections);
    return all;
  }();
  return sections;
}

void bind_config(hrl::TrainConfig& config, OptionBinder& binder) {
  config.bind(binder, method_names(), method_sections());
}

std::vector<MethodInfo> methods() {
  std::vector<MethodInfo> all;
  for (const hrl::Method& m : hrl::methods())
    all.push_back({std::string(m.name), std::string(m.summary), true, m.defaults});
  for (const Baseline& b : kBaselines) all.push_back({b.name, b.summary, false, b.defaults});
  return all;
}

std::vector<std::pair<std::string, std::string>> method_defaults(const std::string& method) {
  for (const Baseline& b : kBaselines)
    if (method == b.name) return b.defaults;
  for (const hrl::Method& m : hrl::methods())
    if (method == m.name) return m.defaults;
  return {};
}

std::vector<std::string> method_names() {
  std::vector<std::string> names;
  for (const MethodInfo& m : methods()) names.push_back(m.name);
  return names;
}

MemoryEstimate method_memory(const hrl::TrainConfig& config, const envs::EnvSpec& env) {
  for (const Baseline& b : kBaselines)
    if (config.phi.method == b.name) return b.memory(config, env);
  return hrl::Trainer::memory_estimate(config, env);  // every hierarchical method
}

std::unique_ptr<hrl::Agent> make_agent(const hrl::TrainConfig& config) {
  for (const Baseline& b : kBaselines)
    if (config.phi.method == b.name) return b.make(config);
  for (const hrl::Method& m : hrl::methods())
    if (config.phi.method == m.name) return std::make_unique<hrl::Trainer>(config);
  throw ConfigError(fmt::format("phi.method: unknown method '{}'; valid: {}", config.phi.method,
                                fmt::join(method_names(), ", ")));
}

}  // namespace lesson::exp
