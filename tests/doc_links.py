#!/usr/bin/env python3
"""Every document the sources cite is in the repository: each `NAME.md` named in a comment or
string of src/, apps/, python/src and python/lesson must be a file, either at the path given
(relative to the repository root) or under docs/. Exits non-zero naming each missing one.

  doc_links.py [ROOT]
"""
import pathlib
import re
import sys

CITED = re.compile(r"(?<![\w/.-])((?:\.\./|[\w.-]+/)*[\w-]+\.md)\b")


def main(root: pathlib.Path) -> int:
    missing = []
    for top in ("src", "apps", "python/src", "python/lesson"):
        for path in sorted((root / top).rglob("*")):
            if path.suffix not in (".h", ".cc", ".py") or not path.is_file():
                continue
            for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                for name in CITED.findall(line):
                    outside = name.startswith("../") or "/../" in name
                    if outside or not ((root / name).is_file() or (root / "docs" / name).is_file()):
                        missing.append(f"{path.relative_to(root)}:{number}: cites {name}, which is not in the repository")
    for m in missing:
        print(m)
    if not missing:
        print("every cited document is in the repository")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main(pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")))
