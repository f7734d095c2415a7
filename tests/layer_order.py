#!/usr/bin/env python3
"""The layer order of the sources (docs/design.md), checked from the include lines.

In src/lesson a file may include its own layer and the layers below it, never one beside or
above it. apps/ (the CLI) and python/src (the bindings) sit above every layer and may include
any of them; tests/ may include any layer too. Everywhere, the project's headers are included
as "lesson/<layer>/<file>.h", in quotes: an angle-bracket <lesson/...> include would pick up an
installed copy before the tree's own. Exits non-zero and names each offending include.

  layer_order.py [ROOT]      check the tree at ROOT (default: the current directory)
  layer_order.py --self-test plant a bad include of each kind in a copy and check that each is caught
"""
import pathlib
import re
import shutil
import sys
import tempfile

# Lowest first; layers on one line are side by side and may not include each other.
ORDER = [
    ["util"],
    ["concurrency", "io"],
    ["envs", "rl"],
    ["subgoal"],
    ["hrl"],
    ["baselines"],  # methods that are agents of their own, on hrl's Agent and evaluation
    ["exp"],
]
RANK = {layer: rank for rank, layers in enumerate(ORDER) for layer in layers}
TOP = len(ORDER)  # apps/, python/src, tests/
QUOTED = re.compile(r'^\s*#\s*include\s+"lesson/([a-z_]+)/')
ANGLED = re.compile(r'^\s*#\s*include\s+<lesson/')
SUFFIXES = (".h", ".cc", ".cpp", ".hpp")


def sources(root: pathlib.Path):
    """(path, layer name, rank) of every C++ file the check covers."""
    lesson = root / "src" / "lesson"
    for path in sorted(lesson.rglob("*")):
        if path.suffix in SUFFIXES and path.is_file():
            layer = path.relative_to(lesson).parts[0]
            yield path, layer, RANK.get(layer)
    for top in ("apps", "python/src", "tests", "bench"):
        for path in sorted((root / top).rglob("*")):
            if path.suffix in SUFFIXES and path.is_file():
                yield path, top, TOP


def check(root: pathlib.Path) -> list:
    bad = []
    for path, layer, rank in sources(root):
        if rank is None:
            bad.append(f"{path}: folder '{layer}' has no place in the layer order (tests/layer_order.py)")
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if ANGLED.match(line):
                bad.append(f"{path}:{number}: includes a project header in angle brackets (<lesson/...>); "
                           f"use quotes, \"lesson/...\"")
                continue
            m = QUOTED.match(line)
            if not m:
                continue
            used = m.group(1)
            if used not in RANK:
                bad.append(f"{path}:{number}: includes unknown layer '{used}'")
            elif used != layer and RANK[used] >= rank:
                where = "beside" if RANK[used] == rank else "above"
                bad.append(f"{path}:{number}: {layer}/ includes {used}/, a layer {where} it")
    return bad


def self_test(root: pathlib.Path) -> int:
    """Each planted include must be reported, and the clean copy must pass."""
    plants = [
        ("src/lesson/rl/planted.cc", '#include "lesson/hrl/trainer.h"\n', "rl/ includes hrl/"),
        ("src/lesson/envs/planted.h", '#include "lesson/rl/sac.h"\n', "envs/ includes rl/, a layer beside"),
        ("apps/planted.cc", "#include <lesson/exp/run.h>\n", "angle brackets"),
        ("tests/planted_test.cc", "#include <lesson/rl/sac.h>\n", "angle brackets"),
        ("python/src/planted.cc", '#include "lesson/nothing/here.h"\n', "unknown layer 'nothing'"),
    ]
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        copy = pathlib.Path(tmp) / "tree"
        for top in ("src", "apps", "python/src", "tests", "bench"):
            if (root / top).exists():
                shutil.copytree(root / top, copy / top,
                                ignore=shutil.ignore_patterns("*.o", "*.so", "__pycache__", "build*"))
        clean = check(copy)
        if clean:
            print("self-test: the unplanted copy already fails:\n  " + "\n  ".join(clean))
            return 1
        for rel, line, expect in plants:
            target = copy / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(line)
            found = [b for b in check(copy) if rel in b]
            if not any(expect in b for b in found):
                print(f"self-test: planted {rel} ({line.strip()}) was not reported as '{expect}': {found}")
                failures += 1
            else:
                print(f"self-test: caught {rel}: {found[0]}")
            target.unlink()
    return 1 if failures else 0


def main(argv) -> int:
    if len(argv) > 1 and argv[1] == "--self-test":
        return self_test(pathlib.Path(argv[2] if len(argv) > 2 else "."))
    root = pathlib.Path(argv[1] if len(argv) > 1 else ".")
    if (root / "lesson").is_dir() and not (root / "src").is_dir():
        root = root.parent  # given src/, as the old form of the command did
    bad = check(root)
    for b in bad:
        print(b)
    if not bad:
        print("layer order holds: " + " < ".join("/".join(l) for l in ORDER) + " < apps, python, tests, bench")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
