#!/usr/bin/env bash
# scripts/keep-evidence: a run's eval.csv is kept under its name and binary's commit (from
# summary.json or RUN:SHA), its progress log gzipped with --progress, its closing-evals.csv if
# it has one; a run without a known commit or without an eval.csv is refused by name, and the
# others are still kept.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
t="$(mktemp -d)"
trap 'rm -rf "$t"' EXIT
fail() { echo "keep_evidence: $*" >&2; exit 1; }
mkdir -p "$t/runs/a-s0" "$t/runs/b-s1" "$t/runs/c-s2" "$t/out"
printf 'episode,env_steps,hard_success\n49,25500,0\n99,50500,0.3\n' > "$t/runs/a-s0/eval.csv"
printf 'episode,reward\n0,1\n' > "$t/runs/a-s0/progress.csv"
printf '{\n  "env": "ant-maze",\n  "lesson": "0.9.0 (abc1234)",\n  "seed": 0\n}\n' > "$t/runs/a-s0/summary.json"
printf 'episode,env_steps,hard_success\n49,25500,1\n' > "$t/runs/b-s1/eval.csv"
echo '{"seed": 1}' > "$t/runs/b-s1/summary.json"   # an older binary: no "lesson" field
echo "an old copy" > "$t/out/a-s0-abc1234.eval.csv"

set +e
msg="$("$root/scripts/keep-evidence" --progress --out "$t/out" "$t/runs/a-s0/" "$t/runs/b-s1" "$t/runs/c-s2" 2>&1)"
rc=$?
set -e
[ $rc = 1 ] || fail "exit status $rc with two bad runs, expected 1"
cmp -s "$t/runs/a-s0/eval.csv" "$t/out/a-s0-abc1234.eval.csv" || fail "a-s0's log was not kept (or the old copy not replaced)"
gzip -dc "$t/out/a-s0-abc1234.progress.csv.gz" | cmp -s - "$t/runs/a-s0/progress.csv" \
  || fail "a-s0's progress log was not kept"
grep -q "a-s0-abc1234.eval.csv: 2 evaluations, last at step 50500; progress log kept" <<< "$msg" || fail "no line for a-s0: $msg"
grep -q "b-s1: the binary's commit is unknown" <<< "$msg" || fail "b-s1 not refused by name: $msg"
grep -q "c-s2/eval.csv does not exist" <<< "$msg" || fail "c-s2 not refused by name: $msg"
[ -z "$(ls "$t/out" | grep b-s1)" ] || fail "b-s1 was kept under a made-up name"
printf 'episode,env_steps,hard_success\n30,15000,0.2\n' > "$t/runs/b-s1/closing-evals.csv"  # an extended run's
msg="$("$root/scripts/keep-evidence" --out "$t/out" "$t/runs/b-s1:0123abcd")"
cmp -s "$t/runs/b-s1/eval.csv" "$t/out/b-s1-0123abcd.eval.csv" || fail "b-s1:0123abcd was not kept"
cmp -s "$t/runs/b-s1/closing-evals.csv" "$t/out/b-s1-0123abcd.closing-evals.csv" || fail "b-s1's closing evaluations were not kept"
grep -q "; closing evaluations kept aside: 1" <<< "$msg" || fail "no word of b-s1's closing evaluations: $msg"
[ ! -e "$t/out/a-s0-abc1234.closing-evals.csv" ] || fail "a closing-evals file was made for a run without one"
[ -z "$(ls -A "$t/out" | grep '^\.')" ] || fail "a temporary file was left behind"
want=$(printf '%o' $((0666 & ~0$(umask))))
[ "$(stat -c %a "$t/out/a-s0-abc1234.eval.csv")" = "$want" ] || fail "a kept log has mode $(stat -c %a "$t/out/a-s0-abc1234.eval.csv"), not $want"
if "$root/scripts/keep-evidence" --out "$t/out" "$t/runs/b-s1:not-a-sha" 2> /dev/null; then fail "a bad SHA was taken"; fi
echo "keep_evidence: ok"
