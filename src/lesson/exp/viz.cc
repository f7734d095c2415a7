// `lesson viz`: one evaluation rollout of a maze run drawn in the maze (x, y) and, where the
// method's policy has a 2-D representation (LESSON's phi, NOR's f, ...), in that space with the
// subgoals as arrows (Figs. 4, 5). Flat methods get the maze panel alone.
#include "lesson/exp/analysis.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/exp/plot.h"
#include "lesson/exp/run.h"
#include "lesson/subgoal/fixed_features.h"
#include "lesson/util/distance.h"

namespace lesson::exp {
namespace fs = std::filesystem;

namespace {

struct Trace {
  std::vector<std::array<float, 3>> xy;      // x, y, t
  std::vector<std::array<float, 3>> latent;  // phi0, phi1, t
  std::vector<std::array<float, 4>> arrows;  // from phi(s_decision) to the subgoal
  size_t latent_dim = 0;                     // the policy's representation size (0: none)
  bool success = false;
};

Trace trace_rollout(hrl::Agent& agent) {
  Trace trace;
  trace.success = agent.rollout(agent.test_env(), [&](const hrl::RolloutStep& s) {
    const auto t = static_cast<float>(s.t);
    trace.xy.push_back({s.position[0], s.position[1], t});
    trace.latent_dim = s.latent.size();
    if (trace.latent_dim != 2) return;
    trace.latent.push_back({s.latent[0], s.latent[1], t});
    if (s.decision && s.subgoal.size() == 2)
      trace.arrows.push_back({s.latent[0], s.latent[1], s.subgoal[0] - s.latent[0], s.subgoal[1] - s.latent[1]});
  });
  return trace;
}

template <size_t N>
void write_block(std::ostream& f, const std::vector<std::array<float, N>>& rows) {
  for (const auto& r : rows) {
    for (size_t i = 0; i < N; ++i) f << r[i] << (i + 1 < N ? " " : "\n");
  }
  f << "\n\n";
}

// Walls, chasms and the start/goal as gnuplot objects, in world coordinates.
std::string maze_objects(const envs::maze::Layout& l) {
  std::string s;
  int id = 1;
  const double h = 0.5 * l.scaling();
  for (int i = 0; i < l.rows(); ++i)
    for (int j = 0; j < l.cols(); ++j) {
      const auto c = l.at(i, j);
      auto [x, y] = l.center(i, j);
      const char* color = c == envs::maze::Cell::kWall    ? "#707070"
                          : c == envs::maze::Cell::kChasm ? "#1a1a4d"
                          : envs::maze::is_movable(c)     ? "#c04040"
                                                          : nullptr;
      if (!color) continue;
      s += fmt::format("set object {} rect from {},{} to {},{} fc rgb '{}' fs solid 0.8 noborder behind\n", id++,
                       x - h, y - h, x + h, y + h, color);
    }
  return s;
}

}  // namespace

VizResult draw_rollout(const fs::path& run, const VizOptions& o) {
  VizResult result;
  std::unique_ptr<hrl::Agent> agent = load_run(run);
  configure_threads(agent->config().run.threads);
  auto* maze = dynamic_cast<envs::maze::MazeEnv*>(&agent->test_env());
  if (!maze) throw std::runtime_error("viz draws maze runs (NChain has no x, y plane)");
  const auto& layout = maze->layout();
  const auto goal = layout.hard_goal();
  // LESSON's trainer (and the methods built on it) calls its space phi; the others by name.
  const auto* rep = agent->representation();
  const std::string name = dynamic_cast<hrl::Trainer*>(agent.get()) || !rep ? "phi" : rep->name();

  std::vector<std::pair<std::string, Trace>> latents;  // (title, trace)
  const Trace final_trace = trace_rollout(*agent);
  const size_t dim = final_trace.latent_dim;
  // Where the movable blocks (Ant Push, Ant Fall) stand when the rollout ends; the layout's
  // cells show where they started.
  std::vector<std::array<double, 2>> blocks_end;
  for (const auto& b : maze->blocks())
    blocks_end.push_back({maze->data()->xpos[3 * b.body], maze->data()->xpos[3 * b.body + 1]});
  const bool has_space = dim == 2;
  if (!has_space)
    result.note = (dim == 0 ? fmt::format("{} has no representation in its policy: the maze panel alone", agent->method())
                               : fmt::format("{}'s representation has {} dimensions: the maze panel alone", agent->method(), dim));
  for (const auto& ck : has_space ? o.checkpoints : std::vector<fs::path>{}) {
    load_checkpoint(*agent, ck);
    latents.emplace_back(fmt::format("{} at {} steps", name, agent->env_steps()), trace_rollout(*agent));
  }
  if (has_space && o.checkpoints.empty())
    latents.emplace_back(fmt::format("{} space at {} steps", name, agent->env_steps()), final_trace);

  std::ostringstream data;
  write_block(data, final_trace.xy);  // index 0
  for (const auto& [title, trace] : latents) {
    write_block(data, trace.latent);
    write_block(data, trace.arrows);
  }
  auto script_for = [&](const fs::path& tmp_png, const fs::path& data_file) {
  const int panels = 1 + static_cast<int>(latents.size());
  std::string s = fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'sans,10'\nset output '{}'\n"
      "set multiplot layout 1,{} title '{}: hard-goal rollout ({})' noenhanced\n"
      "set palette defined (0 '#d62728', 1 '#1f77b4')\nset cbrange [0:{}]\nset size ratio -1\n",
      o.width / (has_space ? 1 : 2), o.height, gnuplot_quoted(tmp_png.string()), panels, agent->config().run.env,
      final_trace.success ? "reached the goal" : "did not reach the goal",
      std::max<size_t>(1, final_trace.xy.size()));
  // Left: the maze in x, y, each block's end position outlined over its start.
  s += maze_objects(layout);
  for (size_t b = 0; b < blocks_end.size(); ++b) {
    const double h = 0.5 * layout.scaling();
    const auto [x, y] = blocks_end[b];
    s += fmt::format("set object {} rect from {},{} to {},{} fs empty border lc rgb '#c04040' lw 2 dt 2 front\n",
                     1000 + b, x - h, y - h, x + h, y + h);
    s += fmt::format("set label {} 'block at the end' at {},{} center front tc rgb '#801010'\n", 10 + b, x,
                     y + 0.6 * h);
  }
  s += fmt::format("set xrange [{}:{}]\nset yrange [{}:{}]\n", layout.x_low() - layout.scaling(),
                   layout.x_high() + layout.scaling(), layout.y_low() - layout.scaling(),
                   layout.y_high() + layout.scaling());
  s += fmt::format(
      "set title 'x, y (colour: time step{})'\nset xlabel 'x'\nset ylabel 'y'\nset cblabel 'step'\n"
      "set label 1 'start' at 0,0 point pt 7 ps 1.5 lc rgb 'black' offset 0.8,0.8\n"
      "set label 2 'goal' at {},{} point pt 3 ps 2.5 lw 2 lc rgb '#2ca02c' offset 0.8,0.8\n"
      "plot '{}' index 0 using 1:2:3 with lines lw 2.5 lc palette notitle\n",
      blocks_end.empty() ? "" : "; red: the block at the start, dashed: at the end", goal[0], goal[1],
      gnuplot_quoted(data_file.string()));
  s += "unset object\nunset label\nset autoscale\nset size noratio\nset size ratio -1\n";
  for (size_t i = 0; i < latents.size(); ++i) {
    s += fmt::format(
        "set title '{} (arrows: {}(s) to subgoal)' noenhanced\nset xlabel '{}_1' noenhanced\nset ylabel '{}_2' noenhanced\n"
        "plot '{}' index {} using 1:2:3 with lines lw 2 lc palette notitle, "
        "'{}' index {} using 1:2:3:4 with vectors head filled size screen 0.008,20 lc rgb 'black' notitle\n",
        gnuplot_quoted(latents[i].first), gnuplot_quoted(name), gnuplot_quoted(name), gnuplot_quoted(name),
        gnuplot_quoted(data_file.string()), 1 + 2 * i,
        gnuplot_quoted(data_file.string()),
        2 + 2 * i);
  }
  s += "unset multiplot\n";
  return s;
  };
  run_gnuplot(script_for, o.out, data.str());
  result.success = final_trace.success;
  return result;
}

}  // namespace lesson::exp
