// lesson._core: the C++ side of `import lesson` (python/lesson/__init__.py wraps it in the
// Gymnasium conventions). Environments, the vector env (its arrays are numpy views of the C++
// buffers: no copy and no Python object per step), training runs and a loaded run's policy.
// The GIL is released wherever C++ runs for long (steps of the vector env, training, rollouts).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <fmt/format.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "lesson/envs/maze/render.h"
#include "lesson/envs/random_actions.h"
#include "lesson/envs/registry.h"
#include "lesson/envs/vector_env.h"
#include "lesson/exp/guard.h"
#include "lesson/exp/methods.h"
#include "lesson/exp/run.h"
#include "lesson/util/options.h"
#include "lesson/util/version.h"

namespace py = pybind11;
using namespace pybind11::literals;

namespace lesson::python {
namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

// {"goal_mode": "eval", "max_episode_steps": 100} -> the key=value text the CLI's -o takes.
std::vector<std::string> assignments(const py::dict& options) {
  std::vector<std::string> out;
  for (const auto& [key, value] : options) {
    std::string text;
    if (py::isinstance<py::bool_>(value))
      text = value.cast<bool>() ? "true" : "false";
    else if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
      for (const auto& v : value) text += (text.empty() ? "" : ",") + py::str(v).cast<std::string>();
    } else {
      text = py::str(value).cast<std::string>();
    }
    out.push_back(py::str(key).cast<std::string>() + "=" + text);
  }
  return out;
}

envs::EnvOptions env_options(const py::dict& options) {
  envs::EnvOptions o;
  OptionBinder binder;
  o.bind(binder);
  binder.apply(assignments(options));
  return o;
}

// Every env option of o, as text (the form OptionBinder prints and takes).
py::dict option_texts(envs::EnvOptions& o) {
  OptionBinder binder;
  o.bind(binder);
  py::dict out;
  for (const auto& d : binder.docs()) out[py::str(d.key)] = d.current;
  return out;
}

py::array_t<float> to_array(const std::vector<float>& v) {
  py::array_t<float> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::dict box(const envs::BoxSpace& b) {
  return py::dict("low"_a = b.low, "high"_a = b.high);
}

py::dict spec_dict(const envs::EnvSpec& s) {
  return py::dict("name"_a = s.name, "observation"_a = box(s.observation),
                  "achieved_goal"_a = box(s.achieved_goal), "desired_goal"_a = box(s.desired_goal),
                  "action"_a = box(s.action), "action_max"_a = s.action_max,
                  "max_episode_steps"_a = s.max_episode_steps,
                  "success_distance"_a = s.success_distance,
                  "success_ends_episode"_a = s.success_ends_episode);
}

py::tuple obs_tuple(const envs::Obs& o) {
  return py::make_tuple(to_array(o.observation), to_array(o.achieved_goal), to_array(o.desired_goal));
}

void check_length(const char* what, py::ssize_t got, size_t expected) {
  if (got != static_cast<py::ssize_t>(expected))
    throw py::value_error(fmt::format("{} has {} entries, expected {}", what, got, expected));
}

// Rows of `dim` floats from an array of shape (..., dim): the row count.
py::ssize_t rows_of(const FloatArray& a, size_t dim, const char* what) {
  if (a.ndim() < 1 || a.shape(a.ndim() - 1) != static_cast<py::ssize_t>(dim))
    throw py::value_error(fmt::format("{}: the last axis must have {} entries", what, dim));
  return a.size() / static_cast<py::ssize_t>(dim);
}

// compute_reward over arrays of goals of shape (..., dim): rewards of shape (...).
py::array_t<double> compute_reward(const envs::GoalEnv& env, const FloatArray& achieved,
                                   const FloatArray& desired) {
  const size_t ag = env.spec().achieved_goal.dim(), dg = env.spec().desired_goal.dim();
  const py::ssize_t n = rows_of(achieved, ag, "achieved_goal");
  if (rows_of(desired, dg, "desired_goal") != n)
    throw py::value_error("achieved_goal and desired_goal hold different numbers of goals");
  std::vector<py::ssize_t> shape(achieved.shape(), achieved.shape() + achieved.ndim() - 1);
  py::array_t<double> out(shape);
  double* r = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i)
    r[i] = env.compute_reward({achieved.data() + i * ag, ag}, {desired.data() + i * dg, dg});
  return out;
}

// A numpy view of a VectorEnv buffer, shape (n, dim) or (n,), kept alive by `owner`.
template <class T>
py::array view(std::vector<T>& v, int n, py::handle owner, const char* dtype = nullptr) {
  const py::ssize_t cols = static_cast<py::ssize_t>(v.size()) / n;
  std::vector<py::ssize_t> shape = cols == 1 && dtype ? std::vector<py::ssize_t>{n}
                                                      : std::vector<py::ssize_t>{n, cols};
  if (dtype) return py::array(py::dtype(dtype), shape, v.data(), owner);
  return py::array_t<T>(shape, v.data(), owner);
}

class Run {
 public:
  explicit Run(const std::string& dir) : dir_(dir), agent_(exp::load_run(dir)) {
    exp::configure_threads(agent_->config().run.threads);
  }
  hrl::Agent& agent() { return *agent_; }
  envs::GoalEnv& env(const std::string& goal) {
    if (goal == "hard") return agent_->test_env();
    if (goal == "random") return agent_->train_env();
    throw py::value_error(fmt::format("goal must be 'hard' or 'random', not '{}'", goal));
  }
  const std::string dir_;

 private:
  std::unique_ptr<hrl::Agent> agent_;
};

class Policy {
 public:
  explicit Policy(Run& run)
      : policy_(run.agent().greedy_policy()),
        spec_(run.agent().train_env().spec()),
        action_(spec_.action.dim()) {}
  void reset() { policy_->reset(); }
  py::array_t<float> act(const FloatArray& observation, const FloatArray& achieved,
                         const FloatArray& desired) {
    check_length("observation", observation.size(), spec_.observation.dim());
    check_length("achieved_goal", achieved.size(), spec_.achieved_goal.dim());
    check_length("desired_goal", desired.size(), spec_.desired_goal.dim());
    obs_.observation.assign(observation.data(), observation.data() + observation.size());
    obs_.achieved_goal.assign(achieved.data(), achieved.data() + achieved.size());
    obs_.desired_goal.assign(desired.data(), desired.data() + desired.size());
    decision_ = policy_->act(obs_, action_);
    return to_array(action_);
  }
  bool decision() const { return decision_; }
  py::object subgoal() const {
    if (policy_->subgoal().empty()) return py::none();
    return to_array(policy_->subgoal());
  }

 private:
  std::unique_ptr<hrl::Agent::Policy> policy_;
  envs::EnvSpec spec_;
  envs::Obs obs_;
  std::vector<float> action_;
  bool decision_ = false;
};

py::dict rollout(Run& run, const std::string& goal) {
  envs::GoalEnv& env = run.env(goal);
  std::vector<int> t;
  std::vector<float> observation, position, latent, subgoal;
  bool success;
  {
    py::gil_scoped_release release;
    success = run.agent().rollout(env, [&](const hrl::RolloutStep& s) {
      t.push_back(s.t);
      observation.insert(observation.end(), s.observation.begin(), s.observation.end());
      position.insert(position.end(), s.position.begin(), s.position.end());
      latent.insert(latent.end(), s.latent.begin(), s.latent.end());
      subgoal.insert(subgoal.end(), s.subgoal.begin(), s.subgoal.end());
    });
  }
  const auto n = static_cast<py::ssize_t>(t.size());
  auto rows = [n](const std::vector<float>& v) -> py::object {
    if (v.empty()) return py::none();
    py::array_t<float> a({n, static_cast<py::ssize_t>(v.size()) / n});
    std::copy(v.begin(), v.end(), a.mutable_data());
    return a;
  };
  return py::dict("success"_a = success, "t"_a = py::array_t<int>(n, t.data()),
                  "observation"_a = rows(observation), "position"_a = rows(position),
                  "latent"_a = rows(latent), "subgoal"_a = rows(subgoal));
}

py::dict train(const std::string& preset, const std::string& out, const std::string& method,
               const std::string& variant, std::optional<uint64_t> seed, std::optional<long> steps,
               const py::dict& overrides, bool resume, bool progress) {
  exp::TrainOptions o;
  o.out = out;
  o.progress = progress;
  o.total_steps = steps;
  hrl::TrainConfig config;
  if (resume) {
    if (!preset.empty() || overrides.size() != 0 || seed)
      throw ConfigError("resume continues a run as configured; it takes no preset, overrides or seed");
    o.resume = true;
  } else {
    if (preset.empty()) throw ConfigError("a preset is required (or resume=True)");
    exp::PresetRequest req;
    req.preset = preset;
    req.method = method;
    req.variant = variant;
    req.seed = seed;
    req.steps = steps;
    req.sets = assignments(overrides);
    config = exp::resolve_config(req);
  }
  exp::TrainResult r;
  {
    py::gil_scoped_release release;
    r = exp::train_run(config, o);
  }
  if (r.stopped_by != 0)
    throw exp::StoppedBySignal(
        r.stopped_by, fmt::format("stopped by {} after episode {} (env step {}), checkpoint "
                                  "written; continue with lesson.train(out=..., resume=True)",
                                  exp::signal_name(r.stopped_by), r.episodes, r.env_steps));
  return py::dict("episodes"_a = r.episodes, "env_steps"_a = r.env_steps,
                  "last_hard_success"_a = r.last_hard_success,
                  "best_hard_success"_a = r.best_hard_success, "wall_seconds"_a = r.wall_seconds,
                  "finished"_a = r.finished);
}

}  // namespace
}  // namespace lesson::python

PYBIND11_MODULE(_core, m) {
  using namespace lesson;
  using namespace lesson::python;
  m.doc() = "C++ core of the lesson package (use `import lesson`)";
  // One math thread, as `lesson train` runs: LibTorch's default OpenMP pool would otherwise spin
  // beside the caller's own threads (run.threads raises it where a run asks).
  exp::configure_threads(1);
  py::register_exception<ConfigError>(m, "ConfigError", PyExc_ValueError);
  py::register_exception<exp::StoppedBySignal>(m, "StoppedBySignal", PyExc_KeyboardInterrupt);

  m.def("env_names", [] { return envs::env_names(); });
  m.def("env_option_docs", [] {
    envs::EnvOptions o;
    OptionBinder b;
    o.bind(b);
    py::list out;
    for (const auto& d : b.docs())
      out.append(py::dict("key"_a = d.key, "type"_a = d.type, "default"_a = d.current, "doc"_a = d.doc));
    return out;
  });
  m.def(
      "resolved_env_options",
      [](const py::dict& options) {
        envs::EnvOptions o = env_options(options);
        return option_texts(o);
      },
      "options"_a = py::dict());
  // The [env] options of the preset `name` trains with (every option, as text).
  m.def("preset_env_options", [](const std::string& name) {
    exp::PresetRequest request;
    request.preset = name;
    hrl::TrainConfig c = exp::resolve_config(request);
    return option_texts(c.env);
  });
  m.def("version", [] { return std::string(version()); });
  m.def("commit", [] { return std::string(commit()); });
  m.def("method_names", [] { return exp::method_names(); });
  m.def("preset_names", [] { return exp::preset_names(); });

  py::class_<envs::GoalEnv>(m, "Env")
      .def(py::init([](const std::string& name, const py::dict& options) {
             return envs::make_env(name, env_options(options));
           }),
           "name"_a, "options"_a = py::dict())
      .def_property_readonly("spec", [](const envs::GoalEnv& e) { return spec_dict(e.spec()); })
      .def_property_readonly("elapsed_steps", &envs::GoalEnv::elapsed_steps)
      .def("reset",
           [](envs::GoalEnv& e, std::optional<uint64_t> seed) { return obs_tuple(e.reset(seed)); },
           "seed"_a = py::none())
      .def("step",
           [](envs::GoalEnv& e, const FloatArray& action) {
             check_length("action", action.size(), e.spec().action.dim());
             const envs::Step s = e.step({action.data(), static_cast<size_t>(action.size())});
             return py::make_tuple(to_array(s.obs->observation), to_array(s.obs->achieved_goal),
                                   to_array(s.obs->desired_goal), s.reward, s.success, s.truncated);
           },
           "action"_a)
      .def("compute_reward", &compute_reward, "achieved_goal"_a, "desired_goal"_a);

  // Frames of a maze env for GoalEnv.render() (render_mode "rgb_array"): the renderer of
  // `lesson viz --video`, its goal region drawn in green.
  py::class_<envs::maze::MazeRenderer>(m, "Renderer")
      .def(py::init([](const envs::GoalEnv& env, int width, int height) {
             const auto* maze = dynamic_cast<const envs::maze::MazeEnv*>(&env);
             if (!maze) throw py::value_error(fmt::format("{} has no picture to render (only the mazes)", env.spec().name));
             if (width < 16 || height < 16 || width > 4096 || height > 4096)
               throw py::value_error(fmt::format("render size {}x{}: each side from 16 to 4096", width, height));
             return std::make_unique<envs::maze::MazeRenderer>(*maze, width, height);
           }),
           "env"_a, "width"_a, "height"_a, py::keep_alive<1, 2>())
      .def("frame", [](envs::maze::MazeRenderer& r, envs::GoalEnv& env) {
        auto& maze = dynamic_cast<envs::maze::MazeEnv&>(env);
        const auto& goal = env.obs().desired_goal;
        std::vector<envs::maze::Marker> markers{
            {{goal[0], goal[1], goal.size() > 2 ? goal[2] : 0.5}, {0.2f, 0.9f, 0.3f, 0.35f}, env.spec().success_distance}};
        std::vector<uint8_t> rgb;
        r.render(maze, markers, nullptr, "", rgb);
        py::array_t<uint8_t> out({r.height(), r.width(), 3});
        std::copy(rgb.begin(), rgb.end(), out.mutable_data());
        return out;
      }, "env"_a);

  py::class_<envs::RandomActions>(m, "RandomActions")
      .def(py::init([](const envs::GoalEnv& env, uint64_t seed) {
             return std::make_unique<envs::RandomActions>(env.spec().action, seed);
           }),
           "env"_a, "seed"_a, py::keep_alive<1, 2>())
      .def("next", [](envs::RandomActions& r) {
        const auto a = r.next();
        return to_array(std::vector<float>(a.begin(), a.end()));
      });

  py::class_<envs::VectorEnv>(m, "VectorEnv")
      .def(py::init([](const std::string& name, int n, int threads, const py::dict& options) {
             return std::make_unique<envs::VectorEnv>(name, env_options(options), n, threads);
           }),
           "name"_a, "n"_a, "threads"_a = 1, "options"_a = py::dict())
      .def_property_readonly("size", &envs::VectorEnv::size)
      .def_property_readonly("threads", &envs::VectorEnv::threads)
      .def_property_readonly("spec", [](const envs::VectorEnv& v) { return spec_dict(v.spec()); })
      .def("reset",
           [](envs::VectorEnv& v, std::optional<uint64_t> seed) {
             py::gil_scoped_release release;
             v.reset(seed);
           },
           "seed"_a = py::none())
      .def("step",
           [](envs::VectorEnv& v, const FloatArray& actions) {
             const size_t dim = v.spec().action.dim();
             if (actions.ndim() != 2 || actions.shape(0) != v.size() ||
                 actions.shape(1) != static_cast<py::ssize_t>(dim))
               throw py::value_error(
                   fmt::format("actions must have shape ({}, {})", v.size(), dim));
             py::gil_scoped_release release;
             v.step(actions.data());
           },
           "actions"_a)
      .def("arrays", [](py::object self) {
        auto& v = self.cast<envs::VectorEnv&>();
        const int n = v.size();
        return py::dict("observation"_a = view(v.observation, n, self),
                        "achieved_goal"_a = view(v.achieved_goal, n, self),
                        "desired_goal"_a = view(v.desired_goal, n, self),
                        "final_observation"_a = view(v.final_observation, n, self),
                        "final_achieved_goal"_a = view(v.final_achieved_goal, n, self),
                        "reward"_a = view(v.reward, n, self, "float64"),
                        "terminated"_a = view(v.terminated, n, self, "bool"),
                        "truncated"_a = view(v.truncated, n, self, "bool"),
                        "success"_a = view(v.success, n, self, "bool"));
      })
      .def("compute_reward", [](envs::VectorEnv& v, const FloatArray& a, const FloatArray& d) {
        return compute_reward(v.env(0), a, d);
      });

  m.def("train", &train, "preset"_a = "", "out"_a, "method"_a = "", "variant"_a = "reference",
        "seed"_a = py::none(), "steps"_a = py::none(), "overrides"_a = py::dict(),
        "resume"_a = false, "progress"_a = true);

  py::class_<Run>(m, "Run")
      .def(py::init<const std::string&>(), "dir"_a)
      .def_property_readonly("method", [](Run& r) { return r.agent().method(); })
      .def_property_readonly("env_steps", [](Run& r) { return r.agent().env_steps(); })
      .def_property_readonly("episodes", [](Run& r) { return r.agent().episode(); })
      .def_property_readonly("spec", [](Run& r) { return spec_dict(r.agent().train_env().spec()); })
      .def("evaluate",
           [](Run& r, int episodes) {
             double hard, random;
             {
               py::gil_scoped_release release;  // as `lesson eval`: hard goal, then random goals
               hard = r.agent().evaluate_success(r.agent().test_env(), episodes).success;
               random = r.agent().evaluate_success(r.agent().train_env(), episodes).success;
             }
             return py::dict("hard_success"_a = hard, "random_success"_a = random);
           },
           "episodes"_a = 10)
      .def("rollout", &rollout, "goal"_a = "hard")
      .def("env", &Run::env, "goal"_a = "hard", py::return_value_policy::reference_internal)
      .def("policy", [](Run& r) { return std::make_unique<Policy>(r); }, py::keep_alive<0, 1>());

  py::class_<Policy>(m, "Policy")
      .def("reset", &Policy::reset)
      .def("act", &Policy::act, "observation"_a, "achieved_goal"_a, "desired_goal"_a)
      .def_property_readonly("decision", &Policy::decision)
      .def_property_readonly("subgoal", &Policy::subgoal);
}
