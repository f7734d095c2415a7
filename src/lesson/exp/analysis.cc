#include "lesson/exp/analysis.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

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

std::vector<StabilityCurve> read_stability_csv(const fs::path& path) {
  io::check_csv_header(path, {"label", "env_steps", "change", "spread", "relative"});
  const io::CsvTable table(path);
  std::vector<StabilityCurve> curves;
  for (size_t r = 0; r < table.rows(); ++r) {
    const std::string& label = table.text(r, 0);
    if (curves.empty() || curves.back().label != label) {
      if (std::any_of(curves.begin(), curves.end(), [&](const StabilityCurve& c) { return c.label == label; }))
        throw std::runtime_error(fmt::format("{}: the rows of '{}' are not together (line {})", path.string(),
                                             label, r + 2));
      curves.push_back({label, {}});
    }
    curves.back().rows.push_back({table.integer(r, 1), table.number(r, 2), table.number(r, 3), table.number(r, 4)});
  }
  if (curves.empty()) throw std::runtime_error(fmt::format("{} holds no stability rows", path.string()));
  return curves;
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

}  // namespace lesson::exp
