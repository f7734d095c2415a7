// Every method of `lesson train --method` (phi.method), in one list: the hierarchical ones
// (hrl/methods.h: a subgoal space the Trainer learns over), then the baselines that are agents
// of their own (baselines/). The CLI, the config checks, sweeps and the benchmark read it.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "lesson/hrl/agent.h"
#include "lesson/util/options.h"
#include "lesson/util/memory_estimate.h"

namespace lesson::exp {

struct MethodInfo {
  std::string name, summary;
  bool hierarchical = false;  // it has a subgoal space (slowness, viz and transfer need one)
  // Keys the method sets over the preset's values (and under --set): what differs in how the
  // method's own code ran the same task.
  std::vector<std::pair<std::string, std::string>> defaults;
};

std::vector<MethodInfo> methods();
// Every method's own config section (flat.*, emi.*, nor.*, dco.*, hess.*), in key order.
std::span<const SectionType> method_sections();
// config.bind with every method name and section: the one way a config gets all its keys.
void bind_config(hrl::TrainConfig& config, OptionBinder& binder);
std::vector<std::string> method_names();
// The method's defaults (MethodInfo::defaults); none for an unknown name.
std::vector<std::pair<std::string, std::string>> method_defaults(const std::string& method);
// The run's agent: the method named by config.phi.method; a ConfigError naming the key and the
// valid names for an unknown one.
std::unique_ptr<hrl::Agent> make_agent(const hrl::TrainConfig& config);
// What a run of the method will hold in memory (each method's own memory_estimate).
MemoryEstimate method_memory(const hrl::TrainConfig& config, const envs::EnvSpec& env);

}  // namespace lesson::exp
