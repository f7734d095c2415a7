// `lesson eval --swap`: each combination of a run's learned parts taken from one checkpoint or
// another, evaluated by the shared protocol.
#include "lesson/exp/analysis.h"

#include <fmt/format.h>

#include <stdexcept>

#include "lesson/exp/run.h"
#include "lesson/io/archive.h"

namespace lesson::exp {
namespace fs = std::filesystem;

SwapTable swap_parts(const fs::path& run, const fs::path& a, const fs::path& b, int episodes,
                     bool hard_only) {
  auto agent = load_run(run, a);
  configure_threads(agent->config().run.threads);
  SwapTable table;
  table.parts = agent->parts();
  if (table.parts.empty())
    throw std::runtime_error(fmt::format("method '{}' of run {} has no parts to swap", agent->method(),
                                         run.string()));
  const io::Archive archive_a = io::Archive::load(a), archive_b = io::Archive::load(b);
  table.a_steps = agent->env_steps();
  agent->load(archive_b);  // checks that b is a checkpoint of this configuration, as a whole
  table.b_steps = agent->env_steps();
  const size_t n = table.parts.size();
  for (unsigned mask = 0; mask < (1u << n); ++mask) {
    SwapRow row;
    agent->load(archive_a);  // a's state, its envs' streams included: every row starts alike
    for (size_t i = 0; i < n; ++i)
      if (mask & (1u << i)) {
        agent->load_part(archive_b, table.parts[i]);
        row.from_b.push_back(table.parts[i]);
      }
    row.hard = agent->evaluate_success(agent->test_env(), episodes);
    if (hard_only)
      row.random = {hrl::kNaN, hrl::kNaN};
    else
      row.random = agent->evaluate_success(agent->random_goal_env(), episodes);
    table.rows.push_back(std::move(row));
  }
  return table;
}

}  // namespace lesson::exp
