#!/usr/bin/env python3
"""Steps/s of lesson.VectorEnv (N copies stepped in C++ threads, results in preallocated numpy
arrays) against N lesson.make envs stepped one by one from Python, on the same actions.

    PYTHONPATH=build/python python3 bench/python_vector_env.py [--env point-maze] [--n 8]
        [--threads 2] [--steps 2000]

Prints one line per setting and a JSON summary. Take numbers on an otherwise idle machine.
"""
import argparse
import json
import time

import numpy as np

import lesson


def python_loop(name, n, steps, actions):
    envs = [lesson.make(name) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=i)
    t0 = time.perf_counter()
    for t in range(steps):
        for i, env in enumerate(envs):
            _, _, terminated, truncated, _ = env.step(actions[t % len(actions), i])
            if terminated or truncated:
                env.reset()
    return n * steps / (time.perf_counter() - t0)


def vector(name, n, threads, steps, actions):
    vec = lesson.VectorEnv(name, n, threads=threads)
    vec.reset(seed=0)
    t0 = time.perf_counter()
    for t in range(steps):
        vec.step(actions[t % len(actions)])
    return n * steps / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="point-maze")
    p.add_argument("--n", type=int, default=8)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=2000)
    a = p.parse_args()
    space = lesson.make(a.env).action_space
    rng = np.random.default_rng(0)
    actions = rng.uniform(space.low, space.high, (64, a.n, space.shape[0])).astype(np.float32)
    result = {"env": a.env, "n": a.n, "steps": a.steps}
    result["python_loop"] = python_loop(a.env, a.n, a.steps, actions)
    print(f"{a.n} envs stepped from Python        {result['python_loop']:10.0f} env steps/s")
    for threads in sorted({1, a.threads}):
        key = f"vector_threads_{threads}"
        result[key] = vector(a.env, a.n, threads, a.steps, actions)
        print(f"VectorEnv n={a.n}, threads={threads}          {result[key]:10.0f} env steps/s "
              f"({result[key] / result['python_loop']:.1f}x)")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
