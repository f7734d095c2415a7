// The hierarchical methods, in one list: each method's name, a line of help and how its subgoal
// space is made. A new subgoal method is a Space in its own file plus one line in methods.cc.
// The whole list of `lesson train --method` (these, then the baselines that are agents of
// their own) is exp/methods.h.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "lesson/hrl/config.h"
#include "lesson/subgoal/exploration.h"
#include "lesson/subgoal/space.h"

namespace lesson::hrl {

struct Method {
  std::string_view name;
  std::string_view summary;
  // The space for a run of `config` whose observations have obs_dim entries; draws what it
  // needs from the run's init stream.
  std::unique_ptr<subgoal::Space> (*make_space)(const TrainConfig& config, int obs_dim,
                                                Rng& init_rng);
  // Its own choice of subgoals beside the policy's, if it has one (null: the policy's only).
  std::unique_ptr<subgoal::Exploration> (*make_exploration)(const TrainConfig& config) = nullptr;
  // Keys it sets over the preset's values (and under --set), as exp/methods.h's baselines do.
  std::vector<std::pair<std::string, std::string>> defaults = {};
  // Its own config sections (HESS's hess.*), beside high.*, low.* and phi.*.
  std::vector<SectionType> sections = {};
};

std::span<const Method> methods();
std::vector<std::string> method_names();
// The method called `name`; a ConfigError that lists the known ones otherwise.
const Method& find_method(std::string_view name);

}  // namespace lesson::hrl
