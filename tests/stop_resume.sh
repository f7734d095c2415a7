#!/usr/bin/env bash
# Graceful stop end to end: SIGTERM stops `lesson train` at an episode end with a checkpoint and
# exit code 75, the resumed run equals an uninterrupted one (every column but wall_*), a second
# writer is refused while the first trains, and `lesson sweep` passes the signal on to its runs.
set -euo pipefail
lesson="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
strip_wall() {
  python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
keep = [i for i, h in enumerate(rows[0]) if not h.startswith("wall_")]
print("\n".join(",".join(r[i] for i in keep) for r in rows))' "$1"
}
rows() { [ -f "$1" ] && wc -l < "$1" || echo 0; }
# Small networks and few updates: the run takes seconds, yet every part learns.
small=(--steps 30000 --set env.max_episode_steps=200 --set eval.interval=5 --set eval.episodes=2
       --set high.random_episodes=5 --set phi.start_episode=1 --set low.actor_hidden=32,32
       --set low.critic_hidden=32,32 --set high.hidden=32,32 --set phi.hidden=16,16
       --set low.updates_per_episode=20 --set high.batch=16)
args=(--preset point-maze --seed 2 "${small[@]}" --quiet)

"$lesson" train "${args[@]}" --out "$work/whole" > /dev/null 2>&1

"$lesson" train "${args[@]}" --out "$work/stopped" > "$work/stop.log" 2>&1 &
pid=$!
for _ in $(seq 600); do [ "$(rows "$work/stopped/progress.csv")" -ge 8 ] && break; sleep 0.1; done
[ "$(rows "$work/stopped/progress.csv")" -ge 8 ] || fail "the run did not start: $(cat "$work/stop.log")"
if "$lesson" train --resume "$work/stopped" --quiet > "$work/second.log" 2>&1; then
  fail "a second writer was let into a run directory in use"
fi
grep -q "in use: process $pid" "$work/second.log" || fail "lock message: $(cat "$work/second.log")"
kill -TERM "$pid"
set +e; wait "$pid"; rc=$?; set -e
[ "$rc" -eq 75 ] || fail "exit $rc after SIGTERM, want 75: $(cat "$work/stop.log")"
grep -q "stopped by SIGTERM after episode" "$work/stop.log" || fail "no stop message: $(cat "$work/stop.log")"
grep -q -- "--resume $work/stopped" "$work/stop.log" || fail "no resume command in the message"
[ "$(rows "$work/stopped/progress.csv")" -lt "$(rows "$work/whole/progress.csv")" ] || fail "stopped too late to test"
"$lesson" train --resume "$work/stopped" --quiet > /dev/null 2>&1
for f in progress eval; do
  diff <(strip_wall "$work/whole/$f.csv") <(strip_wall "$work/stopped/$f.csv") > /dev/null \
    || fail "$f.csv of the stopped-and-resumed run differs from the uninterrupted run"
done

# A sweep forwards the signal: its run stops resumable, the sweep exits 75, and the same
# command continues it to the end.
sweep=("$lesson" sweep --preset point-maze --methods lesson --seeds 3 --out "$work/sweep"
       "${small[@]}")
"${sweep[@]}" > "$work/sweep.log" 2>&1 &
spid=$!
for _ in $(seq 600); do [ "$(rows "$work/sweep/lesson-s3/progress.csv")" -ge 4 ] && break; sleep 0.1; done
kill -TERM "$spid"
set +e; wait "$spid"; rc=$?; set -e
[ "$rc" -eq 75 ] || fail "sweep exit $rc after SIGTERM, want 75: $(cat "$work/sweep.log")"
grep -q "stopped  lesson-s3 (resumable)" "$work/sweep.log" || fail "sweep log: $(cat "$work/sweep.log")"
"${sweep[@]}" > "$work/sweep2.log" 2>&1 || fail "the sweep did not continue: $(cat "$work/sweep2.log")"
grep -q "finished lesson-s3" "$work/sweep2.log" || fail "sweep did not finish the run"
# --set values reach the runs as literal arguments, never through a shell: the run refuses
# the value quoted whole, and nothing in it is executed.
set +e
"$lesson" sweep --preset nchain --methods lesson --seeds 0 --out "$work/inject" --steps 1000 \
  --set "run.env=nchain; touch $work/pwned1 \$(touch $work/pwned2) \`touch $work/pwned3\` '\"" \
  > "$work/inject.log" 2>&1
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "sweep with a bad --set value: exit $rc, want 1"
ls "$work" | grep -q pwned && fail "a --set value was run by a shell"
grep -qF "'nchain; touch $work/pwned1 \$(touch $work/pwned2) \`touch $work/pwned3\` '\"' is not one of" \
  "$work/inject/lesson-s0.log" || fail "the value did not arrive literally: $(cat "$work/inject/lesson-s0.log")"
# A checkpoint write that fails (here: past the file-size limit) is an error naming the file;
# the previous checkpoint stays whole and loadable, and no temporary file is left behind.
set +e
(ulimit -f 300; "$lesson" train --preset point-maze --seed 4 "${small[@]}" --set eval.interval=2 \
   --set eval.episodes=1 --quiet --out "$work/full" > "$work/full.log" 2>&1)
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "exit $rc when the checkpoint cannot be written, want 1: $(cat "$work/full.log")"
grep -q "cannot write $work/full/checkpoints/latest.ckpt" "$work/full.log" || fail "message: $(cat "$work/full.log")"
"$lesson" eval "$work/full" --episodes 1 > /dev/null || fail "the previous checkpoint does not load"
ls "$work/full/checkpoints" | grep -q tmp && fail "a temporary checkpoint file was left behind"
# A full disk, in a tmpfs of its own (user and mount namespaces: no root needed; skipped where
# the kernel refuses them). A finished run is resumed for more steps with 64 KiB left: the
# next checkpoint cannot be written, the error names it, and the previous one is intact.
if unshare -rm true 2> /dev/null; then
  mkdir "$work/disk"
  set +e
  unshare -rm bash -s "$lesson" "$work/disk" > "$work/disk.log" 2>&1 <<'DISK'
set -e
lesson=$1 disk=$2
mount -t tmpfs -o size=48m tmpfs "$disk"
small=(--preset point-maze --seed 6 --steps 4000 --set env.max_episode_steps=200 --set eval.interval=5
       --set eval.episodes=1 --set low.actor_hidden=32,32 --set low.critic_hidden=32,32
       --set high.hidden=32,32 --set phi.hidden=16,16 --quiet)
"$lesson" train "${small[@]}" --out "$disk/run" > /dev/null
sha256sum "$disk/run/checkpoints/latest.ckpt" > "$disk/before.sha"
free=$(df --output=avail -B1 "$disk" | tail -1)
fallocate -l $((free - 65536)) "$disk/filler"
set +e
"$lesson" train --resume "$disk/run" --steps 8000 --quiet
echo "rc=$?"
set -e
sha256sum -c --quiet "$disk/before.sha" && echo "previous checkpoint intact"
"$lesson" eval "$disk/run" --episodes 1 > /dev/null && echo "previous checkpoint loads"
ls "$disk/run/checkpoints" | sed "s/^/left: /"
DISK
  set -e
  grep -q "^rc=1$" "$work/disk.log" || fail "disk full: want exit 1: $(cat "$work/disk.log")"
  grep -q "No space left on device" "$work/disk.log" || fail "disk full: no ENOSPC message: $(cat "$work/disk.log")"
  grep -q "previous checkpoint intact" "$work/disk.log" || fail "disk full: checkpoint changed: $(cat "$work/disk.log")"
  grep -q "previous checkpoint loads" "$work/disk.log" || fail "disk full: checkpoint does not load"
  grep -q "^left: .*tmp" "$work/disk.log" && fail "disk full: a temporary file was left: $(cat "$work/disk.log")"
  echo "disk full: ok"
else
  echo "disk full: skipped (no user namespaces here)"
fi
echo "stop and resume: ok"
