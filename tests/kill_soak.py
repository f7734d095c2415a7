#!/usr/bin/env python3
"""kill -9 soak: trains a small run, kills it with SIGKILL at random moments, resumes it each
time, and checks that the finished run equals one that was never interrupted: progress.csv and
eval.csv (every column but wall_*), the final checkpoint byte for byte, and the TensorBoard
scalars (read here with a parser of our own, no step logged twice).

A third of the kills come at random times, the others are aimed (by polling) at a checkpoint
write or an evaluation. Each kill is classed by what the run was doing: writing a checkpoint (its writer thread,
named lesson-ckpt, was alive), evaluating (the uninterrupted run has an evaluation after the
last episode logged, this one not yet), training, or starting up (nothing logged since the
restart: loading LibTorch, reading the checkpoint, cutting the logs).

  tests/kill_soak.py LESSON_BINARY [--kills N] [--steps N] [--seed S] [--keep DIR]
"""
import argparse
import csv
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time

SMALL = ["--preset", "point-maze", "--seed", "5",
         "--set", "env.max_episode_steps=200", "--set", "eval.interval=4",
         "--set", "eval.episodes=3", "--set", "high.random_episodes=5",
         "--set", "phi.start_episode=1", "--set", "low.actor_hidden=64,64",
         "--set", "low.critic_hidden=64,64", "--set", "high.hidden=32,32",
         "--set", "phi.hidden=16,16", "--set", "low.updates_per_episode=40",
         "--set", "high.batch=16", "--quiet"]


def fail(msg):
    print(f"FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def csv_rows(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.reader(f))


def without_wall(rows):
    keep = [i for i, h in enumerate(rows[0]) if not h.startswith("wall_")]
    return [[r[i] for i in keep] for r in rows]


def varint(buf, at):
    value, shift = 0, 0
    while True:
        b = buf[at]
        at += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return value, at


def fields(buf):
    """(field number, wire type, value) of a protobuf message: varints as ints, fixed64 and
    fixed32 as raw bytes, length-delimited as bytes."""
    at = 0
    while at < len(buf):
        key, at = varint(buf, at)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, at = varint(buf, at)
        elif wire == 1:
            value, at = buf[at:at + 8], at + 8
        elif wire == 2:
            n, at = varint(buf, at)
            value, at = buf[at:at + n], at + n
        elif wire == 5:
            value, at = buf[at:at + 4], at + 4
        else:
            raise ValueError(f"wire type {wire}")
        yield number, wire, value


def scalars(run_dir):
    """Every (tag, step, value) in the run's event files (TFRecord frames of Event messages)."""
    out = []
    for name in sorted(os.listdir(run_dir)):
        if not name.startswith("events.out.tfevents."):
            continue
        data = open(os.path.join(run_dir, name), "rb").read()
        at = 0
        while at < len(data):
            if len(data) - at < 12:
                fail(f"{name}: torn record at byte {at}")
            (length,) = struct.unpack_from("<Q", data, at)
            if len(data) - at < 16 + length:
                fail(f"{name}: torn record at byte {at}")
            payload = data[at + 12:at + 12 + length]
            at += 16 + length
            step, summary = 0, None
            for number, wire, value in fields(payload):
                if number == 2:
                    step = value
                elif number == 5:
                    summary = value
            if summary is None:
                continue
            for number, _, value in fields(summary):
                if number != 1:
                    continue
                tag, v = "", None
                for n2, _, val2 in fields(value):
                    if n2 == 1:
                        tag = val2.decode()
                    elif n2 == 2:
                        (v,) = struct.unpack("<f", val2)
                out.append((tag, step, v))
    return out


def comparable_scalars(run_dir):
    s = scalars(run_dir)
    seen = {}
    for tag, step, v in s:
        if (tag, step) in seen:
            fail(f"{run_dir}: TensorBoard shows {tag} at step {step} twice")
        seen[(tag, step)] = v
    return sorted((t, st, v) for (t, st), v in seen.items() if "/wall_" not in t)


def writer_thread_alive(pid):
    try:
        for tid in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                if f.read().strip() == "lesson-ckpt":
                    return True
    except OSError:
        pass
    return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("lesson")
    ap.add_argument("--kills", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=40000, help="the run's length (more for more kills)")
    ap.add_argument("--keep", help="work directory to keep (default: a temporary one, removed)")
    a = ap.parse_args()
    run_args = [*SMALL, "--steps", str(a.steps)]
    rng = random.Random(a.seed)
    work = a.keep or tempfile.mkdtemp(prefix="lesson_soak_")
    os.makedirs(work, exist_ok=True)
    whole, soak = os.path.join(work, "whole"), os.path.join(work, "soak")
    for d in (whole, soak):
        shutil.rmtree(d, ignore_errors=True)

    t0 = time.time()
    subprocess.run([a.lesson, "train", *run_args, "--out", whole], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    reference_seconds = time.time() - t0
    ref_eval_episodes = {r[0] for r in csv_rows(os.path.join(whole, "eval.csv"))[1:]}

    phases = {"checkpoint": 0, "evaluation": 0, "training": 0, "startup": 0}
    log = open(os.path.join(work, "soak.log"), "w")

    def start():
        if os.path.exists(os.path.join(soak, "config.toml")):
            cmd = [a.lesson, "train", "--resume", soak, "--quiet"]
        else:  # killed before the run wrote its config: start it afresh
            cmd = [a.lesson, "train", *run_args, "--out", soak]
        return subprocess.Popen(cmd, stdout=log, stderr=log)

    def evaluating():
        progress = csv_rows(os.path.join(soak, "progress.csv"))
        evals = {r[0] for r in csv_rows(os.path.join(soak, "eval.csv"))[1:]}
        last = progress[-1][0] if len(progress) > 1 else None
        return last in ref_eval_episodes and last not in evals

    kills = 0
    while kills < a.kills:
        rows_before = len(csv_rows(os.path.join(soak, "progress.csv")))
        p = start()
        # Every third kill at a random time; the others aimed at a checkpoint write or an
        # evaluation (polled for, up to that long), so that kills land in every phase. The
        # delays average the run's length over the number of kills: all of them land before
        # the run ends.
        aim = ("random", "checkpoint", "evaluation")[kills % 3]
        deadline = time.time() + rng.uniform(0.05, max(1.0, 2.0 * reference_seconds / a.kills))
        if aim != "random":
            deadline += 1.0  # past the start-up, in which neither can happen
        while time.time() < deadline and p.poll() is None:
            if aim == "checkpoint" and writer_thread_alive(p.pid):
                break
            if aim == "evaluation" and evaluating():
                break
            time.sleep(0.001 if aim == "checkpoint" else 0.005 if aim == "evaluation" else 0.02)
        if p.poll() is not None:
            if p.returncode != 0:
                fail(f"the run exited {p.returncode} before it was killed; see {work}/soak.log")
            break  # finished before this kill: the run is complete (give it --steps for more)
        checkpointing = writer_thread_alive(p.pid)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        kills += 1
        progress = csv_rows(os.path.join(soak, "progress.csv"))
        evals = {r[0] for r in csv_rows(os.path.join(soak, "eval.csv"))[1:]}
        last = progress[-1][0] if len(progress) > 1 else None
        if checkpointing:
            phases["checkpoint"] += 1
        elif last in ref_eval_episodes and last not in evals:
            phases["evaluation"] += 1
        elif len(progress) <= rows_before:
            phases["startup"] += 1
        else:
            phases["training"] += 1
    p = start()
    if p.wait() != 0:
        fail(f"the last resume exited {p.returncode}; see {work}/soak.log")

    for f in ("progress.csv", "eval.csv"):
        if without_wall(csv_rows(os.path.join(whole, f))) != without_wall(csv_rows(os.path.join(soak, f))):
            fail(f"{f} of the killed-and-resumed run differs from the uninterrupted one ({work})")
    ckpt = os.path.join("checkpoints", "latest.ckpt")
    if open(os.path.join(whole, ckpt), "rb").read() != open(os.path.join(soak, ckpt), "rb").read():
        fail(f"the final checkpoints differ ({work})")
    ref_scalars = comparable_scalars(whole)
    if ref_scalars != comparable_scalars(soak):
        fail(f"the TensorBoard scalars differ ({work})")
    print(f"kill -9 soak: {kills} of {kills} kills survived, nothing lost "
          f"({', '.join(f'{n} {k}' for k, n in phases.items())}); "
          f"{len(csv_rows(os.path.join(whole, 'progress.csv'))) - 1} episodes, "
          f"{len(ref_scalars)} scalars equal; {time.time() - t0:.0f} s")
    if not a.keep:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
