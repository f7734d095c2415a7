"""lesson from Python: the paper's environments, a threaded vector env, and training runs.

    import lesson
    env = lesson.make("ant-maze", goal_mode="eval")      # options: `lesson env options`
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = lesson.VectorEnv("point-maze", 8, threads=2)   # N copies stepped in C++ threads
    result = lesson.train(preset="nchain", out="runs/py-nchain", steps=2000)
    run = lesson.load_run("runs/py-nchain")               # config, CSVs, policy

Environments follow the Gymnasium conventions (dict observations, five-value step, info
["success"], compute_reward); their spaces are gymnasium.spaces objects when gymnasium is
importable and plain objects with the same fields otherwise. Install it with
`pip install --no-build-isolation ./python` (it builds the C++ core with CMake), or build it
with scripts/setup and import it with PYTHONPATH=build/python (README, "Python").
"""
from __future__ import annotations

import os
import tomllib
from typing import Any, Optional

import numpy as np

from . import _core
from ._core import ConfigError, StoppedBySignal, env_names, method_names, preset_names

try:  # real Gymnasium spaces where Gymnasium is there
    import gymnasium as _gym
except ImportError:  # pragma: no cover - depends on the machine
    _gym = None

#: the package's version; __commit__: the git commit its C++ core was built from
__version__: str = _core.version()
__commit__: str = _core.commit()

__all__ = [
    "Box", "ConfigError", "Dict", "EnvSpec", "GoalEnv", "Policy", "RandomActions", "Run", "StoppedBySignal",
    "VectorEnv", "env_names", "env_options", "load_run", "make", "method_names", "preset_names",
    "register", "train",
]


# ---- spaces ----------------------------------------------------------------------------------

class Box:
    """A box of float32 values, with the fields of gymnasium.spaces.Box that agents read."""

    def __init__(self, low, high, dtype=np.float32, seed: Optional[int] = None):
        self.dtype = np.dtype(dtype)
        self.low = np.asarray(low, dtype=self.dtype)
        self.high = np.asarray(high, dtype=self.dtype)
        self.shape = self.low.shape
        self._rng = np.random.default_rng(seed)

    def seed(self, seed: Optional[int] = None) -> None:
        self._rng = np.random.default_rng(seed)

    def sample(self) -> np.ndarray:
        low = np.where(np.isfinite(self.low), self.low, -1.0)
        high = np.where(np.isfinite(self.high), self.high, 1.0)
        return self._rng.uniform(low, high).astype(self.dtype)

    def contains(self, x) -> bool:
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    __contains__ = contains

    def __repr__(self) -> str:
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


class Dict:
    """Named sub-spaces, with the fields of gymnasium.spaces.Dict that agents read."""

    def __init__(self, spaces: dict):
        self.spaces = dict(spaces)

    def __getitem__(self, key):
        return self.spaces[key]

    def keys(self):
        return self.spaces.keys()

    def sample(self) -> dict:
        return {k: s.sample() for k, s in self.spaces.items()}

    def contains(self, x) -> bool:
        return isinstance(x, dict) and x.keys() == self.spaces.keys() and all(
            s.contains(x[k]) for k, s in self.spaces.items())

    __contains__ = contains

    def __repr__(self) -> str:
        return "Dict(" + ", ".join(f"{k}: {s}" for k, s in self.spaces.items()) + ")"


def _box(bounds: dict):
    low = np.asarray(bounds["low"], dtype=np.float32)
    high = np.asarray(bounds["high"], dtype=np.float32)
    if _gym is not None:
        return _gym.spaces.Box(low=low, high=high, dtype=np.float32)
    return Box(low, high)


def _dict_space(spaces: dict):
    return _gym.spaces.Dict(spaces) if _gym is not None else Dict(spaces)


def env_options() -> list[dict]:
    """Every environment option (the keys of `lesson env options`): key, type, default, doc."""
    return _core.env_option_docs()


def _typed_options(texts: dict) -> dict:
    """Option texts ("true", "0.1", "train") as Python values, by each option's declared type."""
    types = {d["key"]: d["type"] for d in _core.env_option_docs()}
    out = {}
    for key, text in texts.items():
        kind = types.get(key, "")
        if kind == "bool":
            out[key] = text == "true"
        elif kind == "int":
            out[key] = int(text)
        elif kind == "float":
            out[key] = float(text)
        else:
            out[key] = text
    return out


# ---- one environment -------------------------------------------------------------------------

_EnvBase = _gym.Env if _gym is not None else object


class EnvSpec:
    """The fields of gymnasium.envs.registration.EnvSpec that code reads (id, entry_point,
    max_episode_steps, kwargs), where Gymnasium is not installed."""

    def __init__(self, id: str, entry_point: str, max_episode_steps: Optional[int], kwargs: dict):
        self.id, self.entry_point, self.max_episode_steps, self.kwargs = id, entry_point, max_episode_steps, kwargs

    def __repr__(self) -> str:
        return f"EnvSpec(id={self.id!r}, max_episode_steps={self.max_episode_steps})"


def _env_id(name: str) -> str:
    return f"lesson/{name}-v0"


class GoalEnv(_EnvBase):
    """One of the paper's goal-conditioned environments (lesson.make).

    Actions outside the action box are taken as the reference's envs take them, the same way in
    C++ and here: the Ant's motors clamp them (MuJoCo's control range), NChain reads only the
    sign, and the Point applies them unclipped (the reference's Quirk E3: its turn is never
    clipped). NaN or infinite actions raise ValueError in every env. step() after the episode
    ended (terminated or truncated) raises RuntimeError: call reset().
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, name: str, core: Optional[Any] = None, render_mode: Optional[str] = None,
                 render_size: tuple = (640, 480), **options):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: the one mode is 'rgb_array'")
        self.render_mode = render_mode
        self._render_size = render_size
        self._renderer = None
        self.name = name
        #: every option of the env, as resolved (the given ones over the env's defaults)
        self.options = _typed_options(_core.resolved_env_options(dict(options)))
        self._env = core if core is not None else _core.Env(name, dict(options))
        spec = self._env.spec
        self.max_episode_steps: int = spec["max_episode_steps"]
        self.action_max: float = spec["action_max"]
        self.success_distance: float = spec["success_distance"]
        self._success_ends = spec["success_ends_episode"]
        self.observation_space = _dict_space({
            "observation": _box(spec["observation"]),
            "achieved_goal": _box(spec["achieved_goal"]),
            "desired_goal": _box(spec["desired_goal"]),
        })
        self.action_space = _box(spec["action"])
        self._ended = False
        self._np_random = None
        kwargs = {"name": name, **self.options}
        if _gym is not None:
            self.spec = _gym.envs.registration.EnvSpec(id=_env_id(name), entry_point="lesson:make",
                                                       max_episode_steps=None, kwargs=kwargs)
        else:
            self.spec = EnvSpec(_env_id(name), "lesson:make", None, kwargs)

    @property
    def np_random(self) -> np.random.Generator:
        """A numpy generator for the caller's own draws, reseeded by reset(seed=...) (the env's
        dynamics draw from its C++ stream, which reset(seed=...) reseeds too)."""
        if self._np_random is None:
            self._np_random = np.random.default_rng()
        return self._np_random

    @np_random.setter
    def np_random(self, value: np.random.Generator) -> None:
        self._np_random = value

    @staticmethod
    def _obs(observation, achieved, desired) -> dict:
        return {"observation": observation, "achieved_goal": achieved, "desired_goal": desired}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts an episode; with a seed, reseeds the env's own stream first (as the CLI)."""
        if options:
            raise ValueError(
                f"reset(options=...) takes no options; environment options ({sorted(options)}) "
                f"are given to lesson.make({self.name!r}, key=value)")
        observation, achieved, desired = self._env.reset(seed)
        if seed is not None:
            self._np_random = np.random.default_rng(seed)
        self._ended = False
        return self._obs(observation, achieved, desired), {"success": False}

    def step(self, action):
        """(obs, reward, terminated, truncated, info): terminated at success where success
        ends the episode (mazes), truncated at the time limit, info["success"] each step."""
        if self._ended:
            raise RuntimeError(f"{self.name}: step() after the episode ended (terminated or truncated); "
                               "call reset() first")
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(-1)
        observation, achieved, desired, reward, success, truncated = self._env.step(a)
        terminated = bool(success and self._success_ends)
        self._ended = terminated or bool(truncated)
        return (self._obs(observation, achieved, desired), float(reward), terminated,
                bool(truncated), {"success": bool(success)})

    def goal_from_achieved(self, achieved_goal) -> np.ndarray:
        """achieved_goal (shape (..., achieved dim)) in the form of desired_goal, for HER-style
        relabelling: the same array for the mazes; for NChain, whose spaces keep the reference's
        shapes (Quirk E7: achieved_goal is the state's 6 bits, desired_goal a 64-entry one-hot,
        as the agents take it), the one-hot of the state the bits encode."""
        ag = np.asarray(achieved_goal, dtype=np.float32)
        dg_dim = self.observation_space["desired_goal"].shape[0]
        if ag.shape[-1] == dg_dim:
            return ag.copy()
        bits = (ag > 0.5).astype(np.int64)
        state = (bits << np.arange(ag.shape[-1])).sum(-1)
        out = np.zeros(ag.shape[:-1] + (dg_dim,), np.float32)
        np.put_along_axis(out, state[..., None], 1.0, axis=-1)
        return out

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """The reward for goals of shape (..., dim), vectorised (goal relabelling)."""
        r = self._env.compute_reward(np.asarray(achieved_goal, dtype=np.float32),
                                     np.asarray(desired_goal, dtype=np.float32))
        return float(r) if np.ndim(r) == 0 else r

    @property
    def elapsed_steps(self) -> int:
        return self._env.elapsed_steps

    @property
    def unwrapped(self):
        return self

    def render(self) -> Optional[np.ndarray]:
        """The current state from above as an RGB frame, shape (height, width, 3), uint8, with
        the goal's success region in green (render_mode="rgb_array"; the mazes only). Drawn by
        MuJoCo on OSMesa, as `lesson viz --video` draws; None where render_mode is None, as in
        Gymnasium."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            width, height = self._render_size
            self._renderer = _core.Renderer(self._env, width, height)
        return self._renderer.frame(self._env)

    def close(self) -> None:
        self._renderer = None

    def __repr__(self) -> str:
        return f"lesson.GoalEnv({self.name!r}, {self.options})"


def make(name: str, *, raw: bool = False, render_mode: Optional[str] = None, **options) -> GoalEnv:
    """The environment called name (lesson.env_names()) as the preset of that name trains on it,
    with options as `lesson env options` lists them over the preset's, e.g.
    lesson.make("point-maze", goal_mode="eval", max_episode_steps=200). So a policy trained by
    `lesson train --preset point-maze` acts on lesson.make("point-maze") as it is (the preset
    turns on the (cos, sin) heading, point_heading_sincos). raw=True: the env's own defaults
    (the reference implementation's env), whatever its preset sets."""
    return GoalEnv(name, render_mode=render_mode, **_preset_options(name, raw, options))


def _preset_options(name: str, raw: bool, options: dict) -> dict:
    """options over those of the preset called name (none where raw or where there is none)."""
    base = {} if raw or name not in _core.preset_names() else _core.preset_env_options(name)
    return {**_typed_options(base), **options}


class RandomActions:
    """Uniform random actions from their own stream: the actions `lesson env rollout --seed S`
    steps with are RandomActions(env, S + 1)."""

    def __init__(self, env: GoalEnv, seed: int):
        self._r = _core.RandomActions(env._env, seed)

    def next(self) -> np.ndarray:
        return self._r.next()


# ---- many environments -----------------------------------------------------------------------

class VectorEnv:
    """n copies of one environment stepped together in C++ threads.

    reset() and step() return numpy views of preallocated C++ buffers, refreshed in place by
    every call: copy what you keep, or pass copy=True to get fresh arrays from every call (a
    copy per call: slower for small envs). action_space and observation_space are batched
    (a leading axis of n); single_action_space and single_observation_space are one env's. Ended episodes reset at once (autoreset): after a step where
    env i terminated or was truncated, row i holds the next episode's first observation and
    info["final_observation"][i] the last one of the episode that ended. Env i is reseeded with
    seed + i by reset(seed=...). The results do not depend on threads. Options as for
    lesson.make (the preset's env unless raw=True).
    """

    def __init__(self, name: str, n: int, *, threads: int = 1, raw: bool = False, copy: bool = False,
                 **options):
        self.name = name
        self._copy = copy
        options = _preset_options(name, raw, options)  # as lesson.make: the preset's env
        self._v = _core.VectorEnv(name, n, threads, dict(options))
        self.num_envs = n
        self.threads = self._v.threads
        single = GoalEnv(name, **options)
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        # The batched spaces, as gymnasium.vector envs have them: a leading axis of n.
        batched = lambda b: Box(np.tile(b.low, (n, 1)), np.tile(b.high, (n, 1)))
        self.action_space = batched(single.action_space)
        self.observation_space = Dict({k: batched(single.observation_space[k])
                                       for k in ("observation", "achieved_goal", "desired_goal")})
        self.max_episode_steps = single.max_episode_steps
        a = self._v.arrays()
        self._obs = {k: a[k] for k in ("observation", "achieved_goal", "desired_goal")}
        self._reward, self._terminated, self._truncated = a["reward"], a["terminated"], a["truncated"]
        self._info = {"success": a["success"], "final_observation": a["final_observation"],
                      "final_achieved_goal": a["final_achieved_goal"]}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if options:
            raise ValueError("reset(options=...) takes no options; give them to VectorEnv(...)")
        self._v.reset(seed)
        return self._out(self._obs), self._out(self._info)

    def step(self, actions):
        """actions of shape (n, action dim) -> (obs, reward, terminated, truncated, info)."""
        self._v.step(np.ascontiguousarray(actions, dtype=np.float32))
        return (self._out(self._obs), self._out(self._reward), self._out(self._terminated),
                self._out(self._truncated), self._out(self._info))

    def _out(self, x):
        """The buffers as they are (views, the default) or copies (copy=True)."""
        if not self._copy:
            return x
        return {k: v.copy() for k, v in x.items()} if isinstance(x, dict) else x.copy()

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        return self._v.compute_reward(np.asarray(achieved_goal, dtype=np.float32),
                                      np.asarray(desired_goal, dtype=np.float32))

    def close(self) -> None:
        pass


# ---- runs ------------------------------------------------------------------------------------

def train(preset: Optional[str] = None, out: Optional[str] = None, *, method: Optional[str] = None,
          variant: str = "reference", seed: Optional[int] = None, steps: Optional[int] = None,
          overrides: Optional[dict] = None, resume: bool = False, progress: bool = True) -> dict:
    """`lesson train` in this process: trains (or, with resume=True, continues) the run in out.

    overrides are the CLI's --set keys ({"high.c": 50, "run.learner_threads": 1}). The live
    progress line goes to stderr unless progress=False. A SIGINT/SIGTERM stops the run at the
    next episode boundary with a checkpoint written, and raises lesson.StoppedBySignal.
    Returns episodes, env_steps, last/best hard-goal success, wall_seconds and finished.
    """
    if out is None:
        raise ValueError("out (the run directory) is required")
    return _core.train(preset or "", os.fspath(out), method or "", variant, seed, steps,
                       dict(overrides or {}), resume, progress)


def _read_csv(path: str) -> np.ndarray:
    """A run's CSV as a numpy structured array (one field per column)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(header)))
    return np.rec.fromarrays(data.T, names=header) if data.shape[0] else \
        np.zeros(0, dtype=[(h, float) for h in header])


class Policy:
    """A loaded run's greedy policy, as evaluation runs it: act(obs) for each state of an
    episode since reset(); the same actions as `lesson eval`, bit for bit.

    A hierarchical policy keeps state within an episode (its subgoal, the step count to the next
    decision), so a batch of observations, one row per env of a VectorEnv, is acted on by one
    copy of the policy per row: act() takes rows too, and predict(obs, episode_start=...) resets
    the rows whose episode starts, as SB3's loops call it."""

    def __init__(self, core, make_core=None):
        self._p = core
        self._make_core = make_core  # more copies, for batched observations
        self._rows: list = []

    def reset(self) -> None:
        """Start of an episode (every row's, for batches): the next act() takes a new decision."""
        self._p.reset()
        for p in self._rows:
            p.reset()

    @staticmethod
    def _parts(obs: dict):
        return tuple(np.asarray(obs[k], dtype=np.float32) for k in ("observation", "achieved_goal", "desired_goal"))

    def act(self, obs: dict) -> np.ndarray:
        """The action for obs (a dict as GoalEnv.reset and step return it), of the env's action
        shape, within its bounds; for a batch (arrays of shape (n, dim)), shape (n, action dim)."""
        o, ag, g = self._parts(obs)
        if o.ndim == 1:
            return self._p.act(o, ag, g)
        self._grow(o.shape[0])
        return np.stack([self._rows[i].act(o[i], ag[i], g[i]) for i in range(o.shape[0])])

    def predict(self, obs: dict, state=None, episode_start=None, deterministic: bool = True):
        """(action, None), as Stable-Baselines3's policies answer: for one observation or a
        batch; rows with episode_start true are reset first. The policy is the greedy one
        evaluation runs: deterministic=False is refused."""
        if not deterministic:
            raise ValueError("a loaded run's policy is its greedy (evaluation) policy: deterministic=False "
                             "has no stochastic counterpart here")
        o = np.asarray(obs["observation"])
        if episode_start is not None:
            starts = np.atleast_1d(np.asarray(episode_start, dtype=bool))
            if o.ndim == 1:
                if starts[0]:
                    self._p.reset()
            else:
                self._grow(o.shape[0])
                for i in np.flatnonzero(starts):
                    self._rows[i].reset()
        return self.act(obs), None

    def _grow(self, n: int) -> None:
        if self._make_core is None:
            raise ValueError("this policy acts on one env at a time (load it with Run.policy() for batches)")
        while len(self._rows) < n:
            p = self._make_core()
            p.reset()
            self._rows.append(p)

    @property
    def subgoal(self) -> Optional[np.ndarray]:
        """The current absolute subgoal in phi space (None for flat methods)."""
        return self._p.subgoal


class Run:
    """A run directory: its config (config.toml as a dict), progress and eval (the CSVs as numpy
    structured arrays; progress is None where the directory has none, as an export without its
    log) and its latest checkpoint loaded, with the policy it evaluates."""

    def __init__(self, directory):
        self.dir = os.fspath(directory)
        self._run = _core.Run(self.dir)
        with open(os.path.join(self.dir, "config.toml"), "rb") as f:
            self.config: dict = tomllib.load(f)
        # An export (`lesson export`) may come without its progress log: None there.
        progress = os.path.join(self.dir, "progress.csv")
        self.progress = _read_csv(progress) if os.path.exists(progress) else None
        self.eval = _read_csv(os.path.join(self.dir, "eval.csv"))

    @property
    def method(self) -> str:
        return self._run.method

    @property
    def env_steps(self) -> int:
        return self._run.env_steps

    @property
    def episodes(self) -> int:
        return self._run.episodes

    def policy(self) -> Policy:
        """The run's greedy policy at its latest checkpoint, as `lesson eval` acts: call
        reset() at each episode's start, then act(obs) for each of its observations."""
        return Policy(self._run.policy(), self._run.policy)

    def env(self, goal: str = "hard") -> GoalEnv:
        """The run's own evaluation env ("hard": the fixed hard goal; "random": the training
        env), in the state the checkpoint left it: stepping it with policy() replays what
        evaluate() and `lesson eval` would do next."""
        return GoalEnv(self.config["run"]["env"], core=self._run.env(goal),
                       **{**self.config.get("env", {}), "goal_mode": "eval" if goal == "hard" else "train"})

    def evaluate(self, episodes: int = 10) -> dict:
        """`lesson eval`: hard-goal, then random-goal success over episodes rollouts each."""
        return self._run.evaluate(episodes)

    def rollout(self, goal: str = "hard") -> dict:
        """One evaluation rollout: success, and per state t, observation, position (x, y),
        latent phi(s) and subgoal (None for flat methods)."""
        return self._run.rollout(goal)


def register() -> list[str]:
    """Registers every env with Gymnasium as "lesson/<name>-v0" (entry point lesson:make, so
    gymnasium.make("lesson/point-maze-v0") is lesson.make("point-maze")); returns the ids.
    Gymnasium also calls it through the package's "gymnasium.envs" entry point. The env ends its
    own episodes (truncated at its time limit), so no TimeLimit wrapper is asked for."""
    import gymnasium  # ImportError where Gymnasium is not installed
    ids = []
    for name in env_names():
        gymnasium.register(id=_env_id(name), entry_point="lesson:make", kwargs={"name": name},
                           max_episode_steps=None, disable_env_checker=False)
        ids.append(_env_id(name))
    return ids


def load_run(directory) -> Run:
    """The run in `directory` (a `lesson train` output or a `lesson export`): its config as a
    dict, progress and eval as numpy structured arrays, and its latest checkpoint loaded.

        run = lesson.load_run("runs/pm-s3")
        env, policy = run.env("hard"), run.policy()   # or lesson.make(run.config["run"]["env"])
        obs, _ = env.reset(); policy.reset()
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
    """
    return Run(directory)
