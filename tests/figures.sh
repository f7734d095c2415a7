#!/usr/bin/env bash
# Every figure docs/results.md shows is redrawn from docs/evidence by scripts/figures (the
# pictures of single rollouts, *-viz-*.png, excepted: they need the runs), and the script draws
# each one without error.
set -euo pipefail
lesson="$1"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
listed="$("$root/scripts/figures" --list)"
missing=0
for f in $(grep -o 'figures/[A-Za-z0-9_.-]*\.png' "$root/docs/results.md" | sed 's|figures/||' | sort -u); do
  case "$f" in *-viz-*) continue ;; esac
  if ! grep -qx "$f" <<< "$listed"; then
    echo "docs/results.md shows figures/$f, which scripts/figures does not draw" >&2
    missing=1
  fi
done
[ "$missing" = 0 ]
"$root/scripts/figures" --lesson "$lesson" --out "$out"
for f in $listed; do
  [ -s "$out/$f" ] || { echo "scripts/figures drew no $f" >&2; exit 1; }
done
echo "figures: $(wc -w <<< "$listed") drawn from docs/evidence"
