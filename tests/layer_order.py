#!/usr/bin/env python3
"""The layer order of src/lesson (DESIGN.md), checked from the include lines: a file may include
its own layer and the layers below it, never one beside or above it. Exits non-zero and names
each offending include."""
import pathlib
import re
import sys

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
INCLUDE = re.compile(r'^\s*#\s*include\s+"lesson/([a-z_]+)/')


def main(src: pathlib.Path) -> int:
    bad = []
    for path in sorted((src / "lesson").rglob("*")):
        if path.suffix not in (".h", ".cc") or not path.is_file():
            continue
        layer = path.relative_to(src / "lesson").parts[0]
        if layer not in RANK:
            bad.append(f"{path}: folder '{layer}' has no place in the layer order (tests/layer_order.py)")
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            m = INCLUDE.match(line)
            if not m:
                continue
            used = m.group(1)
            if used not in RANK:
                bad.append(f"{path}:{number}: includes unknown layer '{used}'")
            elif used != layer and RANK[used] >= RANK[layer]:
                where = "beside" if RANK[used] == RANK[layer] else "above"
                bad.append(f"{path}:{number}: {layer}/ includes {used}/, a layer {where} it")
    for b in bad:
        print(b)
    if not bad:
        print("layer order holds: " + " < ".join("/".join(l) for l in ORDER))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "src")))
