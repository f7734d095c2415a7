#include "lesson/exp/analysis.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "lesson/envs/maze/maze_env.h"
#include "lesson/io/archive.h"
#include "lesson/io/csv.h"
#include "lesson/exp/plot.h"
#include "lesson/exp/run.h"
#include "lesson/subgoal/fixed_features.h"
#include "lesson/subgoal/slowness.h"
#include "lesson/util/distance.h"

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

// sqrt(mean ||v - mean v||^2) over rows of width w.
double spread(const std::vector<float>& rows, int w) {
  const size_t n = rows.size() / w;
  double total = 0;
  for (int j = 0; j < w; ++j) {
    double mean = 0, sq = 0;
    for (size_t i = 0; i < n; ++i) mean += rows[i * w + j];
    mean /= n;
    for (size_t i = 0; i < n; ++i) sq += (rows[i * w + j] - mean) * (rows[i * w + j] - mean);
    total += sq / n;
  }
  return std::sqrt(total);
}

// The transitions' first states through f, as rows of f.dim().
std::vector<float> encode_states(const subgoal::Space& f, const std::vector<Transition>& ts) {
  std::vector<float> out(ts.size() * f.dim());
  for (size_t i = 0; i < ts.size(); ++i) f.encode_one(ts[i].obs, {out.data() + i * f.dim(), static_cast<size_t>(f.dim())});
  return out;
}

SlownessRow slowness_row(const subgoal::Space& f, const std::vector<Transition>& ts,
                         std::string name, std::string detail) {
  const double s = mean_change(f, ts);
  return {std::move(name), s, std::move(detail), s / spread(encode_states(f, ts), f.dim())};
}

// 1 - SSE / SST of the least-squares affine fit of y (n rows of width k) on x (n rows of
// width p, p small), all k outputs pooled.
double r_squared(const std::vector<double>& x, int p, const std::vector<double>& y, int k) {
  const size_t n = y.size() / k;
  const int q = p + 1;  // with the intercept
  auto feature = [&](size_t i, int a) { return a == 0 ? 1.0 : x[i * p + a - 1]; };
  std::vector<double> xtx(q * q, 0.0);
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < q; ++a)
      for (int b = 0; b < q; ++b) xtx[a * q + b] += feature(i, a) * feature(i, b);
  double sse = 0, sst = 0;
  for (int d = 0; d < k; ++d) {
    std::vector<double> m = xtx, beta(q, 0.0);
    for (int a = 0; a < q; ++a)
      for (size_t i = 0; i < n; ++i) beta[a] += feature(i, a) * y[i * k + d];
    // Gaussian elimination with partial pivoting; a (near-)constant feature gets weight 0.
    std::vector<int> used(q, 1);
    for (int col = 0; col < q; ++col) {
      int piv = col;
      for (int r = col + 1; r < q; ++r)
        if (std::abs(m[r * q + col]) > std::abs(m[piv * q + col])) piv = r;
      if (std::abs(m[piv * q + col]) < 1e-12 * (1 + std::abs(xtx[0]))) {
        used[col] = 0;
        continue;
      }
      for (int c2 = 0; c2 < q; ++c2) std::swap(m[col * q + c2], m[piv * q + c2]);
      std::swap(beta[col], beta[piv]);
      for (int r = 0; r < q; ++r) {
        if (r == col) continue;
        const double f = m[r * q + col] / m[col * q + col];
        for (int c2 = 0; c2 < q; ++c2) m[r * q + c2] -= f * m[col * q + c2];
        beta[r] -= f * beta[col];
      }
    }
    for (int a = 0; a < q; ++a) beta[a] = used[a] ? beta[a] / m[a * q + a] : 0.0;
    double mean = 0;
    for (size_t i = 0; i < n; ++i) mean += y[i * k + d];
    mean /= n;
    for (size_t i = 0; i < n; ++i) {
      double fit = 0;
      for (int a = 0; a < q; ++a) fit += beta[a] * feature(i, a);
      sse += (y[i * k + d] - fit) * (y[i * k + d] - fit);
      sst += (y[i * k + d] - mean) * (y[i * k + d] - mean);
    }
  }
  return sst > 0 ? 1.0 - sse / sst : 0.0;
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

std::vector<SlownessRow> slowness_table(hrl::Agent& trainer, int transitions, int rollouts, uint64_t seed,
                                        const std::vector<ComparedRun>& compared) {
  if (!trainer.representation())
    throw std::runtime_error(fmt::format("slowness: method '{}' learns no state representation", trainer.method()));
  // Checked before the rollouts: a compared space reads the observations of this run's env.
  for (const auto& c : compared) {
    const std::string& env = trainer.config().run.env;
    if (c.agent->config().run.env != env)
      throw std::runtime_error(fmt::format("slowness: compared run {} is of env '{}', not '{}' as the measured run",
                                           c.label, c.agent->config().run.env, env));
    if (!c.agent->representation())
      throw std::runtime_error(fmt::format("slowness: compared run {} (method '{}' at {} env steps) has no learned "
                                           "representation",
                                           c.label, c.agent->method(), c.agent->env_steps()));
  }
  std::vector<Transition> all;
  for (int r = 0; r < rollouts; ++r) {
    std::vector<std::vector<float>> obs, pos;
    trainer.rollout(trainer.test_env(), [&](const hrl::RolloutStep& s) {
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
  const subgoal::Space& own = *trainer.representation();
  const int k = own.dim();
  const int obs_dim = static_cast<int>(all[0].obs.size());
  rows.push_back(slowness_row(own, all, own.name(), "the run's representation"));
  for (const auto& c : compared)
    rows.push_back(slowness_row(*c.agent->representation(), all, c.agent->representation()->name(),
                                fmt::format("{} at {} env steps", c.label, c.agent->env_steps())));

  Rng init(seed + 1);
  subgoal::SlownessConfig cfg = trainer.config().phi.slowness;
  cfg.c = trainer.config().high.c;
  cfg.dim = k;
  const subgoal::Slowness random_phi(obs_dim, cfg, init);
  rows.push_back(slowness_row(random_phi, all, "random-init phi", "LESSON's phi network, untrained"));

  std::vector<int> coords;
  while (static_cast<int>(coords.size()) < std::min(k, obs_dim)) {
    const int c = static_cast<int>(init.below(obs_dim));
    if (std::find(coords.begin(), coords.end(), c) == coords.end()) coords.push_back(c);
  }
  const subgoal::FixedFeatures random_coords("random coordinates", obs_dim, coords);
  std::string which;
  for (int c : coords) which += (which.empty() ? "s[" : ", ") + std::to_string(c);
  rows.push_back(slowness_row(random_coords, all, "random coordinates", which + "]"));

  if (envs::is_maze_env(trainer.config().run.env)) {
    // Oracle (x, y) from the env's true position (the observation hides it in Images tasks).
    double sum = 0;
    std::vector<float> xy;
    for (const auto& t : all) {
      sum += std::hypot(t.pos[0] - t.next_pos[0], t.pos[1] - t.next_pos[1]);
      xy.insert(xy.end(), {t.pos[0], t.pos[1]});
    }
    const double s = sum / all.size();
    rows.push_back({"oracle (x, y)", s, "true robot position", s / spread(xy, 2)});
  }
  return rows;
}

std::vector<DependenceRow> phi_dependence(hrl::Trainer& trainer, int states, uint64_t seed) {
  const rl::EpisodeReplay& replay = trainer.low_replay();
  if (replay.size() == 0) throw std::runtime_error("phi dependence: the run's replay buffer is empty");
  const auto& layout = replay.layout();
  const subgoal::Space& f = trainer.space();
  const int k = f.dim(), obs_dim = layout.obs_dim;
  Rng rng(seed);
  std::vector<double> obs, pos, latent;
  std::vector<float> z(k);
  for (int i = 0; i < states; ++i) {
    const int slot = static_cast<int>(rng.below(replay.size()));
    const int t = static_cast<int>(rng.below(layout.T + 1));
    const float* o = replay.obs(slot, t);
    obs.insert(obs.end(), o, o + obs_dim);
    if (layout.pos_dim >= 2) pos.insert(pos.end(), replay.pos(slot, t), replay.pos(slot, t) + 2);
    f.encode_one({o, static_cast<size_t>(obs_dim)}, z);
    latent.insert(latent.end(), z.begin(), z.end());
  }
  std::vector<DependenceRow> rows;
  if (!pos.empty()) rows.push_back({"position (x, y)", r_squared(pos, 2, latent, k)});
  std::vector<DependenceRow> coords;
  std::vector<double> column(states);
  for (int j = 0; j < obs_dim; ++j) {
    for (int i = 0; i < states; ++i) column[i] = obs[static_cast<size_t>(i) * obs_dim + j];
    coords.push_back({fmt::format("s[{}]", j), r_squared(column, 1, latent, k)});
  }
  std::sort(coords.begin(), coords.end(), [](const auto& a, const auto& b) { return a.r2 > b.r2; });
  rows.insert(rows.end(), coords.begin(), coords.end());
  return rows;
}

std::vector<StabilityRow> phi_stability(hrl::Trainer& trainer, const std::vector<fs::path>& snapshots, int states,
                                        uint64_t seed) {
  const rl::EpisodeReplay& replay = trainer.low_replay();
  if (replay.size() == 0)
    throw std::runtime_error("stability: the run's replay buffer is empty (an export keeps none), nothing to encode");
  const auto& layout = replay.layout();
  Rng rng(seed);
  std::vector<float> obs;
  for (int i = 0; i < states; ++i) {
    const float* o = replay.obs(static_cast<int>(rng.below(replay.size())), static_cast<int>(rng.below(layout.T + 1)));
    obs.insert(obs.end(), o, o + layout.obs_dim);
  }
  subgoal::Space& phi = trainer.space();
  const int k = phi.dim();
  std::vector<float> last, z(static_cast<size_t>(states) * k);
  std::vector<StabilityRow> rows;
  for (const fs::path& file : snapshots) {
    const std::string name = file.filename().string();
    StabilityRow row;
    try {
      row.env_steps = std::stol(name.substr(std::string("phi-step-").size()));
    } catch (const std::exception&) {
      throw std::runtime_error(fmt::format("stability: {} is not named phi-step-N.ckpt", file.string()));
    }
    const io::Archive ar = io::Archive::load(file);
    try {
      rl::StateIo io = rl::StateIo::loading(ar).scope("phi");
      phi.load_transfer(io);
    } catch (const std::exception& e) {
      throw std::runtime_error(fmt::format("stability: {}: {}", file.string(), e.what()));
    }
    phi.encode(obs.data(), states, z.data());
    double change = 0;
    if (!last.empty())
      for (int i = 0; i < states; ++i) {
        const size_t at = static_cast<size_t>(i) * k;
        change += l2_distance({z.data() + at, static_cast<size_t>(k)}, {last.data() + at, static_cast<size_t>(k)}) / states;
      }
    row.spread = spread(z, k);
    row.change = last.empty() ? hrl::kNaN : change;
    row.relative = last.empty() || row.spread == 0 ? hrl::kNaN : change / row.spread;
    rows.push_back(row);
    last = z;
  }
  return rows;
}

std::string stability_csv(const std::vector<StabilityCurve>& curves) {
  std::string text = "label,env_steps,change,spread,relative\n";
  for (const auto& c : curves)
    for (const auto& r : c.rows)
      text += fmt::format("{},{},{},{},{}\n", c.label, r.env_steps, io::fmt_num(r.change), io::fmt_num(r.spread),
                          io::fmt_num(r.relative));
  return text;
}

void plot_stability(const std::vector<StabilityCurve>& curves, const fs::path& png, const std::string& title) {
  std::string data;
  for (const auto& c : curves) {
    for (const auto& r : c.rows)
      // Only where phi moved: a method that trains phi in rounds (HESS) keeps it fixed across
      // some evaluations, and a log scale has no room for zero.
      if (!std::isnan(r.relative) && r.relative > 0) data += fmt::format("{} {}\n", r.env_steps, r.relative);
    data += "\n\n";
  }
  run_gnuplot(
      [&](const fs::path& tmp_png, const fs::path& data_file) {
        std::string script = fmt::format(
            "set terminal pngcairo size 900,520 enhanced font 'sans,11'\nset output '{}'\n"
            "set title '{}' noenhanced\nset xlabel 'environment steps'\n"
            "set ylabel 'mean ||phi_k(s) - phi_{{k-1}}(s)|| / spread of phi_k'\nset format x '%.1s%c'\n"
            "set key top right box opaque noenhanced\nset grid\nset logscale y\n",
            gnuplot_quoted(tmp_png.string()), gnuplot_quoted(title));
        const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"};
        std::string plots;
        for (size_t i = 0; i < curves.size(); ++i)
          plots += fmt::format("{}'{}' index {} using 1:2 with linespoints lw 2 pt 7 ps 0.6 lc rgb '{}' title '{}'", plots.empty() ? "" : ", ",
                               gnuplot_quoted(data_file.string()), i, colors[i % 7], gnuplot_quoted(curves[i].label));
        return script + "plot " + plots + "\n";
      },
      png, data);
}

namespace {

struct Trace {
  std::vector<std::array<float, 3>> xy;      // x, y, t
  std::vector<std::array<float, 3>> latent;  // phi0, phi1, t
  std::vector<std::array<float, 4>> arrows;  // from phi(s_decision) to the subgoal
  bool success = false;
};

Trace trace_rollout(hrl::Trainer& trainer) {
  Trace trace;
  trace.success = trainer.rollout(trainer.test_env(), [&](const hrl::RolloutStep& s) {
    const auto t = static_cast<float>(s.t);
    trace.xy.push_back({s.position[0], s.position[1], t});
    trace.latent.push_back({s.latent[0], s.latent[1], t});
    if (s.decision)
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

void draw_rollout(const fs::path& run, const VizOptions& o) {
  auto trainer = load_hierarchical_run(run, "viz");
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
    load_checkpoint(*trainer, ck);
    latents.emplace_back(fmt::format("phi at {} steps", trainer->env_steps()), trace_rollout(*trainer));
  }
  if (o.checkpoints.empty())
    latents.emplace_back(fmt::format("phi space at {} steps", trainer->env_steps()), final_trace);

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
      o.width, o.height, gnuplot_quoted(tmp_png.string()), panels, trainer->config().run.env,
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
      goal[0], goal[1], gnuplot_quoted(data_file.string()));
  s += "unset object\nunset label\nset autoscale\nset size noratio\nset size ratio -1\n";
  for (size_t i = 0; i < latents.size(); ++i) {
    s += fmt::format(
        "set title '{} (arrows: phi(s) to subgoal)' noenhanced\nset xlabel 'phi_1'\nset ylabel 'phi_2'\n"
        "plot '{}' index {} using 1:2:3 with lines lw 2 lc palette notitle, "
        "'{}' index {} using 1:2:3:4 with vectors head filled size screen 0.008,20 lc rgb 'black' notitle\n",
        gnuplot_quoted(latents[i].first), gnuplot_quoted(data_file.string()), 1 + 2 * i,
        gnuplot_quoted(data_file.string()),
        2 + 2 * i);
  }
  s += "unset multiplot\n";
  return s;
  };
  run_gnuplot(script_for, o.out, data.str());
}

}  // namespace lesson::exp
