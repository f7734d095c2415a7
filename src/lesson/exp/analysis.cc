#include "lesson/exp/analysis.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/exp/archive.h"
#include "lesson/exp/plot.h"
#include "lesson/exp/run.h"
#include "lesson/subgoal/fixed_features.h"
#include "lesson/subgoal/slowness.h"

namespace lesson::exp {
namespace fs = std::filesystem;

namespace {

struct Transition {
  std::vector<float> obs, next_obs, pos, next_pos;
};

double mean_change(const subgoal::Space& f, const std::vector<Transition>& ts) {
  std::vector<std::pair<std::vector<float>, std::vector<float>>> pairs;
  for (const auto& t : ts) pairs.emplace_back(t.obs, t.next_obs);
  return mean_slowness(f, pairs);
}

}  // namespace

double mean_slowness(const subgoal::Space& f,
                     const std::vector<std::pair<std::vector<float>, std::vector<float>>>& pairs) {
  std::vector<float> a(f.dim()), b(f.dim());
  double sum = 0;
  for (const auto& [s, next] : pairs) {
    f.encode_one(s, a);
    f.encode_one(next, b);
    double sq = 0;
    for (int j = 0; j < f.dim(); ++j) sq += (a[j] - b[j]) * (a[j] - b[j]);
    sum += std::sqrt(sq);
  }
  return sum / pairs.size();
}

std::vector<SlownessRow> slowness_table(hrl::Trainer& trainer, int transitions, int rollouts,
                                        uint64_t seed) {
  std::vector<Transition> all;
  for (int r = 0; r < rollouts; ++r) {
    std::vector<std::vector<float>> obs, pos;
    trainer.rollout(trainer.test_env(), [&](const hrl::Trainer::RolloutStep& s) {
      obs.push_back(s.observation);
      pos.push_back(s.position);
    });
    for (size_t t = 0; t + 1 < obs.size(); ++t) all.push_back({obs[t], obs[t + 1], pos[t], pos[t + 1]});
  }
  if (all.empty()) throw std::runtime_error("slowness: the rollouts produced no transitions");
  // The same sample of transitions for every representation.
  Rng rng(seed);
  for (size_t i = 0; i < all.size() && static_cast<int>(i) < transitions; ++i)
    std::swap(all[i], all[i + rng.below(all.size() - i)]);
  if (static_cast<int>(all.size()) > transitions) all.resize(transitions);

  std::vector<SlownessRow> rows;
  const subgoal::Space& own = trainer.space();
  const int k = own.dim();
  const int obs_dim = static_cast<int>(all[0].obs.size());
  rows.push_back({own.name(), mean_change(own, all), "the run's subgoal space"});

  Rng init(seed + 1);
  subgoal::SlownessConfig cfg = trainer.config().phi.slowness;
  cfg.c = trainer.config().high.c;
  const subgoal::Slowness random_phi(obs_dim, cfg, init);
  rows.push_back({"random-init phi", mean_change(random_phi, all), "same network, untrained"});

  std::vector<int> coords;
  while (static_cast<int>(coords.size()) < std::min(k, obs_dim)) {
    const int c = static_cast<int>(init.below(obs_dim));
    if (std::find(coords.begin(), coords.end(), c) == coords.end()) coords.push_back(c);
  }
  const subgoal::FixedFeatures random_coords("random coordinates", obs_dim, coords);
  std::string which;
  for (int c : coords) which += (which.empty() ? "s[" : ", ") + std::to_string(c);
  rows.push_back({"random coordinates", mean_change(random_coords, all), which + "]"});

  if (envs::is_maze_env(trainer.config().run.env)) {
    // Oracle (x, y) from the env's true position (the observation hides it in Images tasks).
    double sum = 0;
    for (const auto& t : all) sum += std::hypot(t.pos[0] - t.next_pos[0], t.pos[1] - t.next_pos[1]);
    rows.push_back({"oracle (x, y)", sum / all.size(), "true robot position"});
  }
  return rows;
}

namespace {

struct Trace {
  std::vector<std::array<float, 3>> xy;      // x, y, t
  std::vector<std::array<float, 3>> latent;  // phi0, phi1, t
  std::vector<std::array<float, 4>> arrows;  // from phi(s_decision) to the subgoal
  bool success = false;
};

Trace trace_rollout(hrl::Trainer& trainer) {
  Trace tr;
  tr.success = trainer.rollout(trainer.test_env(), [&](const hrl::Trainer::RolloutStep& s) {
    const auto t = static_cast<float>(s.t);
    tr.xy.push_back({s.position[0], s.position[1], t});
    tr.latent.push_back({s.latent[0], s.latent[1], t});
    if (s.decision)
      tr.arrows.push_back({s.latent[0], s.latent[1], s.subgoal[0] - s.latent[0], s.subgoal[1] - s.latent[1]});
  });
  return tr;
}

template <size_t N>
void write_block(std::ofstream& f, const std::vector<std::array<float, N>>& rows) {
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

void draw_rollout(const fs::path& run, const VizOptions& o) {
  auto trainer = load_run(run);
  configure_threads(trainer->config().run.threads);
  auto* maze = dynamic_cast<envs::maze::MazeEnv*>(&trainer->test_env());
  if (!maze) throw std::runtime_error("viz draws maze runs (NChain has no x, y plane)");
  if (trainer->space().dim() != 2)
    throw std::runtime_error(fmt::format("viz draws 2-D subgoal spaces; this run's has {}", trainer->space().dim()));
  const auto& layout = maze->layout();
  const auto goal = layout.hard_goal();

  std::vector<std::pair<std::string, Trace>> latents;  // (title, trace)
  const Trace final_trace = trace_rollout(*trainer);
  for (const auto& ck : o.checkpoints) {
    trainer->load(Archive::load(ck));
    latents.emplace_back(fmt::format("phi at {} steps", trainer->env_steps()), trace_rollout(*trainer));
  }
  if (o.checkpoints.empty())
    latents.emplace_back(fmt::format("phi space at {} steps", trainer->env_steps()), final_trace);

  const fs::path data = fs::temp_directory_path() / fmt::format("lesson_viz_{}.dat", ::getpid());
  {
    std::ofstream f(data);
    write_block(f, final_trace.xy);  // index 0
    for (const auto& [title, tr] : latents) {
      write_block(f, tr.latent);
      write_block(f, tr.arrows);
    }
  }
  const fs::path tmp_png = o.out.string() + fmt::format(".tmp.{}.png", ::getpid());
  const int panels = 1 + static_cast<int>(latents.size());
  std::string s = fmt::format(
      "set terminal pngcairo size {},{} enhanced font 'sans,10'\nset output '{}'\n"
      "set multiplot layout 1,{} title '{}: hard-goal rollout ({})' noenhanced\n"
      "set palette defined (0 '#d62728', 1 '#1f77b4')\nset cbrange [0:{}]\nset size ratio -1\n",
      o.width, o.height, tmp_png.string(), panels, trainer->config().run.env,
      final_trace.success ? "reached the goal" : "did not reach the goal",
      std::max<size_t>(1, final_trace.xy.size()));
  // Left: the maze in x, y.
  s += maze_objects(layout);
  s += fmt::format("set xrange [{}:{}]\nset yrange [{}:{}]\n", layout.x_low() - layout.scaling(),
                   layout.x_high() + layout.scaling(), layout.y_low() - layout.scaling(),
                   layout.y_high() + layout.scaling());
  s += fmt::format(
      "set title 'x, y (colour: time step)'\nset xlabel 'x'\nset ylabel 'y'\nset cblabel 'step'\n"
      "set label 1 'start' at 0,0 point pt 7 ps 1.5 lc rgb 'black' offset 0.8,0.8\n"
      "set label 2 'goal' at {},{} point pt 3 ps 2.5 lw 2 lc rgb '#2ca02c' offset 0.8,0.8\n"
      "plot '{}' index 0 using 1:2:3 with lines lw 2.5 lc palette notitle\n",
      goal[0], goal[1], data.string());
  s += "unset object\nunset label\nset autoscale\nset size noratio\nset size ratio -1\n";
  for (size_t i = 0; i < latents.size(); ++i) {
    s += fmt::format(
        "set title '{} (arrows: phi(s) to subgoal)' noenhanced\nset xlabel 'phi_1'\nset ylabel 'phi_2'\n"
        "plot '{}' index {} using 1:2:3 with lines lw 2 lc palette notitle, "
        "'{}' index {} using 1:2:3:4 with vectors head filled size screen 0.008,20 lc rgb 'black' notitle\n",
        latents[i].first, data.string(), 1 + 2 * i, data.string(), 2 + 2 * i);
  }
  s += "unset multiplot\n";
  run_gnuplot(s, o.out, tmp_png, data);
}

}  // namespace lesson::exp
