"""Runs from Python: train, load, and a policy that replays evaluation bit for bit."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import lesson

# Three 500-step Point Maze episodes with an evaluation (one rollout per goal) after each.
SHORT = {"eval.interval": 1, "eval.episodes": 1, "run.learner_threads": 1, "low.updates_per_episode": 20}


@pytest.fixture(scope="module")
def point_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "point"
    result = lesson.train(preset="point-maze", out=out, seed=3, steps=1500, overrides=SHORT,
                          progress=False)
    assert result["finished"] and result["env_steps"] == 1500 and result["episodes"] == 3
    return out


def test_load_run_gives_the_config_and_the_csvs(point_run):
    run = lesson.load_run(point_run)
    assert run.method == "lesson" and run.env_steps == 1500 and run.episodes == 3
    assert run.config["run"]["env"] == "point-maze" and run.config["run"]["seed"] == 3
    assert run.config["eval"]["interval"] == 1
    assert len(run.progress) == 3 and list(run.progress["episode"]) == [0, 1, 2]
    assert list(run.eval["env_steps"]) == [1000, 1500]  # none after episode 0 (algorithm.md 2.4 step 19)
    assert np.all((run.eval["hard_success"] >= 0) & (run.eval["hard_success"] <= 1))


def test_a_python_loop_with_the_policy_replays_the_evaluation_rollout(point_run):
    # Two loads of the same checkpoint: one rolls out in C++ (as evaluation does), the other is
    # stepped from Python, its env and policy driven through the Gymnasium-style API.
    expected = lesson.load_run(point_run).rollout("hard")
    run = lesson.load_run(point_run)
    env, policy = run.env("hard"), run.policy()
    obs, _ = env.reset()
    policy.reset()
    positions, subgoals = [obs["achieved_goal"].copy()], []
    while True:
        action = policy.act(obs)
        subgoals.append(policy.subgoal.copy())
        obs, reward, terminated, truncated, info = env.step(action)
        positions.append(obs["achieved_goal"].copy())
        if terminated or truncated:
            break
    assert np.array_equal(np.array(positions), expected["position"])  # bit for bit
    assert np.array_equal(np.array(subgoals), expected["subgoal"][:-1])
    assert info["success"] == expected["success"]
    assert expected["latent"].shape == (len(positions), 2)


def test_a_policy_trained_by_the_preset_acts_on_make_s_default_env(point_run):
    # The Point Maze preset turns on the (cos, sin) heading: lesson.make follows the preset, so
    # the trained policy takes its observations as they are (it raised "observation has 6
    # entries, expected 7" when make gave the env's raw defaults).
    run = lesson.load_run(point_run)
    env = lesson.make("point-maze", goal_mode="eval")
    assert env.options["point_heading_sincos"] is True
    assert env.options == run.env("hard").options
    policy = run.policy()
    obs, _ = env.reset(seed=0)
    policy.reset()
    action = policy.act(obs)
    assert action.shape == env.action_space.shape
    raw = lesson.make("point-maze", raw=True)
    assert raw.options["point_heading_sincos"] is False
    assert raw.observation_space["observation"].shape[0] == env.observation_space["observation"].shape[0] - 1
    # The repr names every option, so two envs that differ look different.
    assert "point_heading_sincos': True" in repr(env) and "goal_mode': 'eval'" in repr(env)
    assert repr(env) != repr(raw)


def test_evaluate_matches_lesson_eval(point_run, cli):
    ours = lesson.load_run(point_run).evaluate(episodes=2)
    theirs = json.loads(cli("eval", point_run, "--episodes", 2, "--json"))
    assert ours["hard_success"] == theirs["hard_success"]
    assert ours["random_success"] == theirs["random_success"]


def test_an_export_loads_and_acts_without_its_progress_log(point_run, tmp_path, cli):
    out = tmp_path / "export"
    cli("export", point_run, "--out", out)
    (out / "progress.csv").unlink()  # docs/evidence keeps exports this way
    run = lesson.load_run(out)
    assert run.progress is None and list(run.eval["env_steps"]) == [1000, 1500]
    assert np.array_equal(run.rollout("hard")["position"], lesson.load_run(point_run).rollout("hard")["position"])


def test_subgoals_xy_maps_the_hard_rollouts_subgoals_into_the_maze(point_run, tmp_path):
    # scripts/subgoals-xy: the fit's R^2 per axis, and the rollout's positions as evaluation's.
    script = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "subgoals-xy")
    out = tmp_path / "xy.json"
    text = subprocess.run([sys.executable, script, str(point_run), "--random", "2", "--every", "100",
                           "--json", str(out)], check=True, capture_output=True, text=True).stdout
    assert "affine fit over" in text and "R^2 x" in text
    got = json.loads(out.read_text())
    hard = lesson.load_run(point_run).rollout("hard")
    n = len(hard["position"])
    assert got["rollouts"] == 3 and got["steps"] == list(range(0, n, 100))
    assert np.allclose(got["position"], np.asarray(hard["position"])[got["steps"], :2])
    assert all(r2 <= 1 for r2 in got["r2"]) and len(got["subgoal_xy"]) == len(got["steps"])


def test_a_flat_method_has_no_subgoals(tmp_path):
    out = tmp_path / "flat"
    lesson.train(preset="point-maze", out=out, method="sac", steps=600, progress=False,
                 overrides={"eval.interval": 1, "eval.episodes": 1, "flat.random_steps": 100,
                            "flat.batch": 32})
    run = lesson.load_run(out)
    assert run.method == "sac"
    policy = run.policy()
    obs, _ = run.env("random").reset()
    policy.reset()
    assert policy.act(obs).shape == (2,) and policy.subgoal is None
    assert run.rollout("hard")["latent"] is None


def test_bad_input_names_what_is_wrong(tmp_path, point_run):
    with pytest.raises(lesson.ConfigError, match="no-such-preset"):
        lesson.train(preset="no-such-preset", out=tmp_path / "a")
    with pytest.raises(lesson.ConfigError, match="high.cc"):
        lesson.train(preset="point-maze", out=tmp_path / "b", overrides={"high.cc": 3})
    with pytest.raises(lesson.ConfigError, match="resume"):
        lesson.train(preset="point-maze", out=tmp_path / "c", resume=True)
    with pytest.raises(Exception, match="config.toml"):
        lesson.load_run(tmp_path / "missing")
    with pytest.raises(ValueError, match="'hard' or 'random', not 'easy'"):
        lesson.load_run(point_run).env("easy")


def test_predict_and_batched_act_as_sb3_loops_use_them(point_run):
    run = lesson.load_run(point_run)
    single = run.policy()
    vec = lesson.VectorEnv("point-maze", 2, goal_mode="eval")
    obs, _ = vec.reset(seed=0)
    batch = run.policy()
    actions, state = batch.predict(obs, episode_start=np.ones(2, bool))
    assert state is None and actions.shape == (2, 2)
    # Row i acts as a policy of its own on env i's observation.
    one = {k: v[1] for k, v in obs.items()}
    single.reset()
    assert np.array_equal(single.act(one), actions[1])
    with pytest.raises(ValueError, match="deterministic"):
        batch.predict(obs, deterministic=False)
