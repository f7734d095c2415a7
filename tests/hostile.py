#!/usr/bin/env python3
"""The hostile-user probes of issue 31, end to end against the binary: links planted in a run
directory, configs that nest 30,000 deep or were emptied, a checkpoint whose generator state was
zeroed (CRC recomputed), a FIFO as a checkpoint, a network too large for the machine, timeout(1)'s
two SIGTERMs, SIGHUP, a sweep killed with SIGKILL, a resume over a damaged CSV header, and the
CLI's bad numbers. Each must end in a named error, or in a clean stop with a checkpoint, within
seconds; no file outside the run directory may change and no log row may be lost.

  tests/hostile.py LESSON_BINARY [--keep DIR]

Prints one line per probe and a summary: probes, crashes (a signal death), hangs (a timeout),
files touched outside the run directories; exits non-zero unless the last three are all zero.
"""
import argparse
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib

SMALL = ["--preset", "point-maze", "--seed", "4",
         "--set", "env.max_episode_steps=200", "--set", "eval.interval=4",
         "--set", "eval.episodes=2", "--set", "high.random_episodes=5",
         "--set", "phi.start_episode=1", "--set", "low.actor_hidden=32,32",
         "--set", "low.critic_hidden=32,32", "--set", "high.hidden=32,32",
         "--set", "phi.hidden=16,16", "--set", "low.updates_per_episode=20",
         "--set", "high.batch=16", "--quiet"]

def default_signals():
    """In the child: SIGINT and SIGHUP as a terminal would deliver them, even where this script
    runs with them ignored (a background job, nohup), which the child would inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def popen(cmd, **kw):
    return subprocess.Popen(cmd, preexec_fn=default_signals, **kw)


def signalled_run(cmd, sig, after=4.0, ready=None):
    """(returncode, output) of cmd sent sig `after` seconds in (after the file `ready` appears, where
    given: a loaded machine can take longer than `after` to start the process, which then dies of
    the signal before it has handlers); a run that does not end within 60 s more is killed and
    counted as a hang."""
    p = popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    if ready:
        deadline = time.time() + 120
        while not os.path.exists(ready) and p.poll() is None and time.time() < deadline:
            time.sleep(0.1)
    time.sleep(after)
    p.send_signal(sig)
    try:
        p.wait(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        counts["hangs"] += 1
    return p.returncode, p.stdout.read().decode()


counts = {"probes": 0, "crashes": 0, "hangs": 0, "outside files touched": 0, "failed": 0}


def run(cmd, timeout=120, **kw):
    """(returncode, output); a timeout counts as a hang, a signal death as a crash."""
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, preexec_fn=default_signals, **kw)
    except subprocess.TimeoutExpired as e:
        counts["hangs"] += 1
        return None, (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else str(e.stdout)
    if p.returncode < 0 and p.returncode != -signal.SIGTERM:
        counts["crashes"] += 1
    return p.returncode, p.stdout + p.stderr


def check(name, ok, detail=""):
    counts["probes"] += 1
    print(f"{'ok  ' if ok else 'FAIL'} {name}" + ("" if ok else f": {detail.strip()[-600:]}"), flush=True)
    if not ok:
        counts["failed"] += 1


class Outside:
    """A file outside every run directory that planted links point at."""

    def __init__(self, path):
        self.path = path
        with open(path, "w") as f:
            f.write("precious\n")

    def intact(self):
        with open(self.path) as f:
            same = f.read() == "precious\n"
        if not same:
            counts["outside files touched"] += 1
            with open(self.path, "w") as f:
                f.write("precious\n")
        return same


def refused(rc, out, *words):
    return rc is not None and rc > 0 and all(w in out for w in words)


def read(path):
    with open(path, "rb") as f:
        return f.read()


def rewrite_entry(ckpt, key, new_blob):
    """The checkpoint with entry `key` replaced by new_blob (same length) and the CRC recomputed."""
    data = bytearray(read(ckpt))
    assert data[:8] == b"LESSONCK"
    (count,) = struct.unpack_from("<Q", data, 12)
    pos = 20
    for _ in range(count):
        (klen,) = struct.unpack_from("<I", data, pos)
        k = data[pos + 4:pos + 4 + klen].decode()
        (blen,) = struct.unpack_from("<Q", data, pos + 4 + klen)
        start = pos + 12 + klen
        if k == key:
            assert len(new_blob) == blen
            data[start:start + blen] = new_blob
        pos = start + blen
    struct.pack_into("<I", data, len(data) - 4, zlib.crc32(bytes(data[:-4])) & 0xFFFFFFFF)
    return bytes(data)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("lesson")
    ap.add_argument("--keep")
    a = ap.parse_args()
    L = os.path.abspath(a.lesson)
    work = a.keep or tempfile.mkdtemp(prefix="lesson_hostile_")
    os.makedirs(work, exist_ok=True)
    outside = Outside(os.path.join(work, "outside.txt"))
    base = os.path.join(work, "base")
    rc, out = run([L, "train", *SMALL, "--steps", "2000", "--out", base])
    if rc != 0:
        print(out)
        sys.exit("the base run failed")

    def copy_of(name):
        d = os.path.join(work, name)
        shutil.copytree(base, d, symlinks=True)
        return d

    # 1. Links planted where a run writes: refused by name, the outside file untouched.
    for f in ["progress.csv", "eval.csv", "summary.json", "train.lock", "config.toml"]:
        d = copy_of("link-" + f)
        os.remove(os.path.join(d, f))
        os.symlink(outside.path, os.path.join(d, f))
        rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
        check(f"resume with {f} a link out of the run", refused(rc, out, "symbolic link", f) and outside.intact(), out)
    d = copy_of("link-checkpoints")
    target = os.path.join(work, "elsewhere")
    shutil.move(os.path.join(d, "checkpoints"), target)
    os.symlink(target, os.path.join(d, "checkpoints"))
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
    check("resume with checkpoints/ a link out of the run", refused(rc, out, "symbolic link", "checkpoints"), out)
    fresh = os.path.join(work, "fresh-with-link")
    os.makedirs(fresh)
    os.symlink(outside.path, os.path.join(fresh, "progress.csv"))
    rc, out = run([L, "train", *SMALL, "--steps", "1000", "--out", fresh])
    check("a new run into a directory holding a link", refused(rc, out, "symbolic link") and outside.intact(), out)
    # The temporaries of the old scheme (<name>.tmp.<pid>), planted while the run trains: not followed.
    d = copy_of("link-temporaries")
    p = popen([L, "train", "--resume", d, "--steps", "6000", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    rows = len(read(os.path.join(d, "progress.csv")).splitlines())
    for _ in range(600):  # planted once it trains: past its start-up check of the directory
        if len(read(os.path.join(d, "progress.csv")).splitlines()) > rows:
            break
        time.sleep(0.05)
    for name in ["latest.ckpt", "step.ckpt"]:
        try:
            os.symlink(outside.path, os.path.join(d, "checkpoints", f"{name}.tmp.{p.pid}"))
        except FileExistsError:
            pass
    for name in ["progress.csv", "eval.csv", "summary.json"]:
        os.symlink(outside.path, os.path.join(d, f"{name}.tmp.{p.pid}"))
    try:
        p.wait(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        counts["hangs"] += 1
    check("planted temporaries of a running run's pid", p.returncode == 0 and outside.intact(),
          p.stdout.read().decode() if p.stdout else "")

    # 2. Deep TOML: a named error, not SIGSEGV, wherever a config is read.
    deep = "[" + "a." * 30000 + "b]\nx = 1\n"
    deep_file = os.path.join(work, "deep.toml")
    with open(deep_file, "w") as f:
        f.write(deep)
    rc, out = run([L, "train", "--preset", deep_file, "--out", os.path.join(work, "deep-run")])
    check("train --preset with 30,000 levels", refused(rc, out, "nested more than 64 deep"), out)
    rc, out = run([L, "config", "show", "--preset", deep_file])
    check("config show with 30,000 levels", refused(rc, out, "nested more than 64 deep"), out)
    d = copy_of("deep-config")
    with open(os.path.join(d, "config.toml"), "w") as f:
        f.write(deep)
    rc, out = run([L, "train", "--resume", d, "--quiet"])
    check("resume with a 30,000-level config.toml", refused(rc, out, "nested more than 64 deep"), out)
    rc, out = run([L, "eval", d, "--episodes", "1"])
    check("eval with a 30,000-level config.toml", refused(rc, out, "nested more than 64 deep"), out)

    # 3. An all-zero generator state, CRC recomputed: refused at load, no endless loop.
    d = copy_of("zero-rng")
    ckpt = os.path.join(d, "checkpoints", "latest.ckpt")
    with open(ckpt, "wb") as f:
        f.write(rewrite_entry(os.path.join(base, "checkpoints", "latest.ckpt"), "rng.explore", bytes(48)))
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"], timeout=60)
    check("resume from a zeroed rng.explore", refused(rc, out, "rng.explore", "zero"), out)
    rc, out = run([L, "eval", d, "--episodes", "1"], timeout=60)
    check("eval of a zeroed rng.explore", refused(rc, out, "rng.explore"), out)

    # 4. A FIFO as the checkpoint: refused, not blocked in open().
    d = copy_of("fifo")
    ckpt = os.path.join(d, "checkpoints", "latest.ckpt")
    os.remove(ckpt)
    os.mkfifo(ckpt)
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"], timeout=60)
    check("resume from a FIFO checkpoint", refused(rc, out, "FIFO"), out)
    rc, out = run([L, "eval", d, "--episodes", "1"], timeout=60)
    check("eval of a FIFO checkpoint", refused(rc, out, "FIFO"), out)

    # 5. A network that cannot fit: refused with the estimate, before allocating, no directory left.
    big = os.path.join(work, "huge")
    rc, out = run([L, "train", *SMALL, "--set", "low.actor_hidden=65536,65536", "--out", big], timeout=60)
    check("low.actor_hidden=65536,65536", refused(rc, out, "GB of memory", "low.actor_hidden")
          and not os.path.exists(big), out)

    # 6-7. timeout(1)'s two SIGTERMs, and SIGHUP: a clean stop with a checkpoint.
    d = os.path.join(work, "timeout")
    # 20 s: time to start even on a loaded machine (a signal before the handlers are in kills it).
    rc, out = run(["timeout", "20", L, "train", *SMALL, "--steps", "400000", "--out", d], timeout=120)
    check("timeout 20 lesson train", rc == 124 and "stopped by SIGTERM" in out
          and os.path.exists(os.path.join(d, "checkpoints", "latest.ckpt")), f"rc {rc}: {out}")
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
    check("the timed-out run resumes", rc == 0, out)
    d = os.path.join(work, "hup")
    rc, out = signalled_run([L, "train", *SMALL, "--steps", "400000", "--out", d], signal.SIGHUP,
                            ready=os.path.join(d, "config.toml"))
    check("SIGHUP", rc == 75 and os.path.exists(os.path.join(d, "checkpoints", "latest.ckpt")), f"rc {rc}: {out}")

    # 8. A sweep killed with SIGKILL: its run stops with a checkpoint instead of training on; the
    # same command then finishes it.
    sw = os.path.join(work, "sweep")
    sweep = [L, "sweep", "--preset", "point-maze", "--methods", "lesson", "--seeds", "6", "--out", sw,
             *[x for x in SMALL[4:] if x != "--quiet"]]
    # Far more steps than the 30 s below allow: an orphaned run would still hold its lock then.
    p = popen(sweep + ["--steps", "2000000"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    progress = os.path.join(sw, "lesson-s6", "progress.csv")
    for _ in range(600):
        if os.path.exists(progress) and len(read(progress).splitlines()) >= 3:
            break
        time.sleep(0.1)
    p.kill()
    p.wait()
    lock = os.path.join(sw, "lesson-s6", "train.lock")
    orphan_gone = False
    for _ in range(300):
        rc, out = run(["flock", "-n", lock, "true"], timeout=10)
        if rc == 0:
            orphan_gone = True
            break
        time.sleep(0.1)
    if not orphan_gone:
        subprocess.run(["pkill", "-f", os.path.join(sw, "lesson-s6")])
    check("the run of a SIGKILLed sweep stops", orphan_gone
          and os.path.exists(os.path.join(sw, "lesson-s6", "checkpoints", "latest.ckpt")))
    rc, out = run(sweep + ["--steps", "6000"], timeout=300)
    check("the same sweep command finishes it", rc == 0 and "finished lesson-s6" in out and "FAILED" not in out, out)

    # 9. A damaged header: the resume refuses it and no row of either CSV is lost.
    d = copy_of("bogus-header")
    pc = os.path.join(d, "progress.csv")
    with open(pc, "rb") as f:
        text = f.read()
    with open(pc, "wb") as f:
        f.write(b"bogus," + text)
    before = {n: read(os.path.join(d, n)) for n in ["progress.csv", "eval.csv"]}
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
    check("resume over a 'bogus,' header", refused(rc, out, "progress.csv", "bogus")
          and all(read(os.path.join(d, n)) == b for n, b in before.items()), out)
    d = copy_of("short-row")
    pc = os.path.join(d, "progress.csv")
    lines = read(pc).splitlines(keepends=True)
    lines[2] = b"1,2,3\n"
    with open(pc, "wb") as f:
        f.write(b"".join(lines))
    before = read(pc)
    rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
    check("resume over a row of 3 fields", refused(rc, out, "line 3", "3 fields") and read(pc) == before, out)

    # 10. An emptied or cut config.toml: refused naming a missing key, nothing trained.
    for name, cut in [("empty", 0), ("half", 0.5)]:
        d = copy_of(f"{name}-config")
        cfg = os.path.join(d, "config.toml")
        text = read(cfg)
        with open(cfg, "wb") as f:
            f.write(text[:int(len(text) * cut)].rsplit(b"\n", 1)[0] + b"\n" if cut else b"")
        before = read(os.path.join(d, "progress.csv"))
        rc, out = run([L, "train", "--resume", d, "--steps", "3000", "--quiet"])
        check(f"resume with a {name} config.toml", refused(rc, out, "not a complete run config", "missing")
              and read(os.path.join(d, "progress.csv")) == before, out)

    # 11. The CLI's numbers: the valid range named, no directory made.
    for args, words in [(["--steps", "-5"], ["'-5'", "from 1 to"]),
                        (["--steps", "99999999999999999999"], ["from 1 to"]),
                        (["--seed", "-1"], ["'-1'", "from 0 to"])]:
        d = os.path.join(work, "cli")
        rc, out = run([L, "train", "--preset", "point-maze", *args, "--out", d])
        check(f"train {' '.join(args)}", refused(rc, out, *words) and "1797693" not in out
              and not os.path.exists(d), out)
    rc, out = run([L, "train", "--preset", "point-maze", "--out", ""])
    check("train --out ''", refused(rc, out, "empty path"), out)
    spaced = os.path.join(work, "a run dir")
    rc, out = signalled_run([L, "train", *SMALL, "--steps", "400000", "--out", spaced], signal.SIGINT,
                            ready=os.path.join(spaced, "config.toml"))
    check("the resume hint quotes a path with a space", f"--resume '{spaced}'" in out, out)

    # 12. Extending a finished run: the same rows and checkpoint as training to the new total.
    def strip_wall(path):
        lines = [l.split(",") for l in read(path).decode().splitlines()]
        keep = [i for i, h in enumerate(lines[0]) if not h.startswith("wall_")]
        return [[l[i] for i in keep] for l in lines]
    whole, ext = os.path.join(work, "whole-6000"), os.path.join(work, "extended")
    run([L, "train", *SMALL, "--steps", "6000", "--out", whole])
    run([L, "train", *SMALL, "--steps", "3000", "--out", ext])  # ends off the eval interval
    closing_row = read(os.path.join(ext, "eval.csv")).decode().splitlines()[-1]
    rc, out = run([L, "train", "--resume", ext, "--steps", "6000", "--quiet"])
    same = all(strip_wall(os.path.join(whole, f)) == strip_wall(os.path.join(ext, f)) for f in ["progress.csv", "eval.csv"])
    check("a finished run extended equals one trained to the new total", rc == 0 and same and
          read(os.path.join(whole, "checkpoints", "latest.ckpt")) == read(os.path.join(ext, "checkpoints", "latest.ckpt")), out)
    # The closing evaluation's row leaves eval.csv but is not lost: closing-evals.csv keeps it.
    aside = os.path.join(ext, "closing-evals.csv")
    kept_aside = read(aside).decode().splitlines() if os.path.exists(aside) else []
    check("an extension keeps the closing evaluation's row in closing-evals.csv",
          kept_aside[1:] == [closing_row] and kept_aside[0] == read(os.path.join(ext, "eval.csv")).decode().splitlines()[0]
          and closing_row not in read(os.path.join(ext, "eval.csv")).decode().splitlines(), "\n".join(kept_aside))
    exported = os.path.join(work, "extended-export")
    rc, out = run([L, "export", ext, "--out", exported])
    check("an export keeps the closing evaluations too",
          rc == 0 and read(os.path.join(exported, "closing-evals.csv")) == read(aside), out)
    # What config.toml fixes is refused on --resume, by name, not quietly ignored.
    for opt in (["--method", "nor"], ["--variant", "paper"], ["--out", os.path.join(work, "not-made")],
                ["--init-from", whole], ["--seed", "3"]):
        rc, out = run([L, "train", "--resume", ext, *opt, "--quiet"])
        check(f"train --resume with {opt[0]} is refused", refused(rc, out, f"takes no {opt[0]}")
              and not os.path.exists(os.path.join(work, "not-made")), out)
    # The new total is the run's now: config.toml says so, and a plain resume does not go back.
    check("an extension's total is kept in config.toml", "total_steps = 6000" in read(os.path.join(ext, "config.toml")).decode(),
          read(os.path.join(ext, "config.toml")).decode()[:400])

    check("the outside file, at the end", outside.intact())
    print("; ".join(f"{k}: {v}" for k, v in counts.items()))
    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if counts["failed"] or counts["crashes"] or counts["hangs"] or counts["outside files touched"] else 0


if __name__ == "__main__":
    sys.exit(main())
