#!/usr/bin/env bash
# End-to-end checks of the `lesson` CLI: outputs, JSON shapes, and errors with non-zero exits.
set -euo pipefail
lesson="$1"
fail() { echo "FAIL: $*" >&2; exit 1; }

[ "$("$lesson" env list | wc -l)" -eq 9 ] || fail "env list should print nine names"
"$lesson" env list | grep -qx ant-fourrooms || fail "env list lacks ant-fourrooms"

out=$("$lesson" env show ant-fall)
grep -q "hard goal       (0, 12, 2.5)" <<<"$out" || fail "env show ant-fall: hard goal"
grep -q "~  ~" <<<"$out" || fail "env show ant-fall: the chasm is not drawn"

"$lesson" env mjcf ant-push | grep -q '<body name="movable_2_2"' || fail "env mjcf: no block body"

json=$("$lesson" env rollout ant-maze --steps 300 --seed 1 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert j["steps"]==300 and len(j["final_position"])==2 and j["env_steps_per_s"]>0, j' "$json" \
  || fail "env rollout --json"
# Same seed, same result (outside the timing).
a=$("$lesson" env rollout point-maze --steps 200 --seed 3 --json | grep -v steps_per_s)
b=$("$lesson" env rollout point-maze --steps 200 --seed 3 --json | grep -v steps_per_s)
[ "$a" = "$b" ] || fail "env rollout is not reproducible"

json=$("$lesson" bench env --env ant-maze --steps 200 --rounds 1 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert j[0]["env"]=="ant-maze" and j[0]["env_steps_per_s"]>0 and j[0]["bare_steps_per_s"]>0, j' "$json" \
  || fail "bench env --json"
if err=$("$lesson" bench env --env nchain 2>&1); then fail "bench env took nchain (nothing to time)"; fi
grep -q "nchain is not one" <<<"$err" || fail "bench env --env nchain: $err"
json=$("$lesson" bench train --preset nchain --episodes 1 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert all(j[k] > 0 for k in ["env_steps_per_s", "ms_per_episode", "ms_low_update", "us_loop_per_step", "gflop_per_s", "machine_sgemm_gflop_per_s"]) and j["low_updates_per_episode"] == 200, j' "$json" \
  || fail "bench train --json"

# Errors: non-zero exit and a message that lists the valid choices.
if err=$("$lesson" env show ant-mazes 2>&1); then fail "unknown env accepted"; fi
grep -q "ant-fourrooms" <<<"$err" || fail "unknown env error does not list the valid names: $err"
if err=$("$lesson" env rollout ant-maze --option reset_noise=1 2>&1); then fail "unknown option accepted"; fi
grep -q "reset_noise_scale" <<<"$err" || fail "unknown option error does not list the valid keys: $err"
if "$lesson" env rollout ant-maze --bogus >/dev/null 2>&1; then fail "unknown flag accepted"; fi
# Training, evaluation and resume on a tiny NChain run.
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
small=(--set low.actor_hidden=16 --set low.critic_hidden=16 --set high.hidden=16 --set phi.hidden=8
       --set low.updates_per_episode=5 --set eval.interval=2 --set eval.episodes=2)
"$lesson" train --preset nchain --steps 370 --seed 3 --out "$tmp/run" --quiet "${small[@]}" >/dev/null
[ "$(wc -l < "$tmp/run/progress.csv")" -eq 6 ] || fail "train: progress.csv should have 5 episode rows"
head -1 "$tmp/run/progress.csv" | grep -q "coverage" || fail "train: progress.csv lacks coverage"
head -1 "$tmp/run/eval.csv" | grep -q "^episode,env_steps,hard_success,random_success" || fail "train: eval.csv header"
[ -f "$tmp/run/checkpoints/latest.ckpt" ] && [ -f "$tmp/run/summary.json" ] || fail "train: checkpoint or summary missing"
grep -q '^seed = 3$' "$tmp/run/config.toml" || fail "train: config.toml lacks the resolved seed"
json=$("$lesson" eval "$tmp/run" --episodes 2 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert 0 <= j["hard_success"] <= 1 and "random_success" in j, j' "$json" \
  || fail "eval --json"
"$lesson" train --resume "$tmp/run" --steps 518 --quiet >/dev/null
[ "$(wc -l < "$tmp/run/progress.csv")" -eq 8 ] || fail "resume: progress.csv should reach 7 episode rows"
if err=$("$lesson" train --preset nchain --set phi.margn=1 --out "$tmp/bad" 2>&1); then fail "bad key accepted"; fi
grep -q "phi.margn" <<<"$err" || fail "bad key error does not name the key: $err"
if "$lesson" train --preset nope --out "$tmp/bad" >/dev/null 2>&1; then fail "unknown preset accepted"; fi
# Analyses: slowness table (JSON) and the rollout picture on a tiny Point Maze run.
json=$("$lesson" slowness "$tmp/run" --transitions 20 --rollouts 1 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); n=[r["representation"] for r in j["rows"]]; assert n[:3]==["lesson","random-init phi","random coordinates"], n' "$json" \
  || fail "slowness --json"
"$lesson" train --preset point-maze --steps 400 --out "$tmp/pm" --quiet "${small[@]}" --set env.max_episode_steps=200 >/dev/null
"$lesson" viz "$tmp/pm" --out "$tmp/pm.png" >/dev/null
head -c 4 "$tmp/pm.png" | grep -q PNG || fail "viz did not write a PNG"
# A video of two rollouts (200 steps each, half a second on each outcome), rendered headless.
"$lesson" viz "$tmp/pm" --video "$tmp/pm.mp4" --episodes 2 --size 160 | grep -q "2 episode(s)" || fail "viz --video"
frames=$(ffprobe -v error -count_frames -show_entries stream=nb_read_frames,width,height -of csv=p=0 "$tmp/pm.mp4")
[ "$frames" = "160,120,426" ] || fail "viz --video: expected 160x120 and 426 frames, got $frames"
ls "$tmp" | grep -q partial && fail "viz --video left a partial file"
if err=$("$lesson" viz "$tmp/run" --video "$tmp/nc.mp4" 2>&1); then fail "viz --video drew NChain"; fi
grep -q "no maze to draw" <<<"$err" || fail "viz --video error on NChain: $err"
"$lesson" slowness "$tmp/pm" --transitions 20 --rollouts 1 | grep -q "oracle (x, y)" || fail "slowness lacks the oracle row"
# Table 1 across runs: another run's representation on this run's transitions; another env is refused.
json=$("$lesson" slowness "$tmp/pm" --compare "$tmp/pm" --transitions 20 --rollouts 1 --json)
python3 -c 'import json,sys; r=json.loads(sys.argv[1])["rows"]; assert r[1]["representation"]=="lesson" and r[1]["slowness"]==r[0]["slowness"] and r[1]["detail"].endswith("at 400 env steps"), r' "$json" \
  || fail "slowness --compare"
if err=$("$lesson" slowness "$tmp/pm" --compare "$tmp/run" 2>&1); then fail "slowness --compare took an NChain run"; fi
grep -q "is of env 'nchain'" <<<"$err" || fail "slowness --compare error on another env: $err"
# An export: the agent without its replay buffers. It is compared and evaluated as the run itself,
# and does not resume.
"$lesson" export "$tmp/pm" --out "$tmp/pm-export" | grep -q "does not resume" || fail "export"
json=$("$lesson" slowness "$tmp/pm" --compare "$tmp/pm-export" --transitions 20 --rollouts 1 --json)
python3 -c 'import json,sys; r=json.loads(sys.argv[1])["rows"]; assert r[1]["slowness"]==r[0]["slowness"], r' "$json" \
  || fail "slowness --compare of an export"
[ "$("$lesson" eval "$tmp/pm" --episodes 2 --json | grep final_distance)" = \
  "$("$lesson" eval "$tmp/pm-export" --episodes 2 --json | grep final_distance)" ] || fail "an export evaluates otherwise"
if err=$("$lesson" train --resume "$tmp/pm-export" 2>&1); then fail "train --resume took an export"; fi
grep -q "is an export" <<<"$err" || fail "train --resume error on an export: $err"
# Kept checkpoints: evaluate one, and every mix of two checkpoints' parts (phi, low, high).
"$lesson" train --preset point-maze --steps 600 --out "$tmp/kept" --quiet "${small[@]}" --set env.max_episode_steps=200 \
  --set eval.interval=1 --set eval.keep_all_checkpoints=true >/dev/null
first="$tmp/kept/checkpoints/step-0000000400.ckpt"
[ -f "$first" ] || fail "eval.keep_all_checkpoints kept no step-400 checkpoint"
one=$("$lesson" eval "$tmp/kept" --checkpoint "$first" --episodes 2 --json)
swap=$("$lesson" eval "$tmp/kept" --checkpoint "$first" --swap "$tmp/kept/checkpoints/latest.ckpt" --episodes 2 --json)
python3 -c '
import json,sys
one, swap = json.loads(sys.argv[1]), json.loads(sys.argv[2])
rows = swap["rows"]
assert one["env_steps"] == 400 and swap["a_env_steps"] == 400 and swap["b_env_steps"] == 600, (one, swap)
assert [r["from_b"] for r in rows] == [[], ["phi"], ["low"], ["phi", "low"], ["high"], ["phi", "high"], ["low", "high"], ["phi", "low", "high"]], rows
assert rows[0]["hard_final_distance"] == one["hard_final_distance"] and rows[0]["random_success"] == one["random_success"], (one, rows[0])
' "$one" "$swap" || fail "eval --checkpoint / --swap"
"$lesson" eval "$tmp/kept" --checkpoint "$first" --swap "$tmp/kept/checkpoints/latest.ckpt" --episodes 1 --hard-only \
  | grep -c "nan$" | grep -q "^8$" || fail "eval --swap --hard-only should leave random success out"
"$lesson" eval "$tmp/kept" --episodes 1 --low-target-actor | grep -q "hard_success" || fail "eval --low-target-actor"
if "$lesson" eval "$tmp/kept" --hard-only >/dev/null 2>&1; then fail "eval --hard-only without --swap accepted"; fi
if err=$("$lesson" eval "$tmp/kept" --checkpoint "$tmp/kept/checkpoints/nope.ckpt" 2>&1); then fail "eval took a missing checkpoint"; fi
grep -q "nope.ckpt does not exist" <<<"$err" || fail "eval error on a missing checkpoint: $err"
# A baseline (flat SAC) through the same run directory, eval and bench; what needs a subgoal
# space refuses it by name.
"$lesson" train --preset point-maze --method sac --steps 400 --out "$tmp/flat" --quiet --set flat.hidden=32,32 \
  --set flat.random_steps=100 --set env.max_episode_steps=200 --set eval.episodes=2 >/dev/null
grep -q '"method": "sac"' "$tmp/flat/summary.json" || fail "flat sac: summary.json lacks its method"
"$lesson" eval "$tmp/flat" --episodes 2 --json | grep -q hard_success || fail "flat sac: eval"
if err=$("$lesson" eval "$tmp/flat" --low-target-actor 2>&1); then fail "eval --low-target-actor took a flat run"; fi
grep -q "needs a hierarchical run with a DDPG low level" <<<"$err" || fail "eval --low-target-actor error: $err"
if err=$("$lesson" slowness "$tmp/flat" 2>&1); then fail "slowness accepted a flat run"; fi
grep -q "needs a run with a learned representation" <<<"$err" || fail "slowness error on a flat run: $err"
json=$("$lesson" bench train --preset point-maze --method sac --episodes 1 --set flat.hidden=32,32 --json)
python3 -c 'import json,sys; j=json.loads(sys.argv[1]); assert j["method"]=="sac" and j["low_updates_per_episode"]==500 and j["gflop_per_s"]>0, j' "$json" \
  || fail "bench train --method sac"
# A sweep of two methods, resumable, and its coverage plot.
"$lesson" sweep --preset nchain --methods lesson,lowest-bit --seeds 0-1 --jobs 2 --steps 148 --out "$tmp/sweep" "${small[@]}" >/dev/null
[ "$(ls -d "$tmp"/sweep/*/ | wc -l)" -eq 4 ] || fail "sweep: expected four run directories"
"$lesson" sweep --preset nchain --methods lesson,lowest-bit --seeds 0-1 --out "$tmp/sweep" | grep -q "4 skipped as finished" \
  || fail "sweep: finished runs were not skipped"
status=$("$lesson" sweep --status "$tmp/sweep")
grep -q "4 runs: 4 finished" <<<"$status" || fail "sweep --status: $status"
grep -q "lowest-bit-s1 *finished *148/148 steps" <<<"$status" || fail "sweep --status row: $status"
# A run that is not there yet is pending; one whose log ends in an error has failed, with the line.
python3 - "$tmp/sweep/sweep.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1])); j["runs"].append({"name": "lesson-s9", "method": "lesson", "seed": 9})
json.dump(j, open(sys.argv[1], "w"))
PY
rm "$tmp/sweep/lesson-s1/summary.json"; echo "error: checkpoint x is unusable" >> "$tmp/sweep/lesson-s1.log"
status=$("$lesson" sweep --status "$tmp/sweep")
grep -q "lesson-s9 *pending" <<<"$status" || fail "sweep --status pending: $status"
grep -q "lesson-s1 *failed .*error: checkpoint x is unusable" <<<"$status" || fail "sweep --status failed: $status"
grep -q "5 runs: 1 failed, 3 finished, 1 pending" <<<"$status" || fail "sweep --status summary: $status"
# A plan: runs of any presets, methods and settings in one sweep; a plan that asks a finished run
# for more steps resumes it to them, a finished run is skipped, and a bad key fails before any start.
plan() {  # the plan, with chain-lesson's steps
  cat > "$tmp/plan.toml" <<TOML
[[run]]
name = "chain-low"
preset = "nchain"
method = "lowest-bit"
seed = 3
steps = 148
[[run]]
name = "chain-lesson"
preset = "nchain"
seed = 4
steps = $1
set = ["eval.reach_distance=2.5"]
TOML
}
plan 148
"$lesson" sweep --plan "$tmp/plan.toml" --jobs 2 --out "$tmp/plan" --lesson "$lesson" "${small[@]}" >/dev/null || fail "sweep --plan"
grep -q '^seed = 4$' "$tmp/plan/chain-lesson/config.toml" || fail "sweep --plan: the run's seed"
grep -q "^reach_distance = 2.5$" "$tmp/plan/chain-lesson/config.toml" || fail "sweep --plan: the run's set"
plan 296
out=$("$lesson" sweep --plan "$tmp/plan.toml" --out "$tmp/plan" "${small[@]}")
grep -q "1 skipped as finished" <<<"$out" || fail "sweep --plan, extended: $out"
grep -q "chain-lesson *finished *296/296 steps" <<<"$("$lesson" sweep --status "$tmp/plan")" \
  || fail "sweep --plan: the run was not extended to its new steps: $("$lesson" sweep --status "$tmp/plan")"
# A run another process trains in holds a core: with --jobs 1 the next run waits for it, and a run
# that process finished is not started again.
mkdir -p "$tmp/plan2" && cp -r "$tmp/plan/chain-low" "$tmp/plan2/" && mv "$tmp/plan2/chain-low/summary.json" "$tmp/summary.keep"
flock "$tmp/plan2/chain-low/train.lock" sh -c "sleep 3; mv '$tmp/summary.keep' '$tmp/plan2/chain-low/summary.json'" &
sleep 0.5
out=$("$lesson" sweep --plan "$tmp/plan.toml" --jobs 1 --out "$tmp/plan2" "${small[@]}")
wait
grep -q "waiting  chain-low" <<<"$out" || fail "sweep: a run held elsewhere was not waited for: $out"
grep -A1 "waiting  chain-low" <<<"$out" | grep -q "finished chain-low (by the process that held it" \
  || fail "sweep: a run started while another held a core, or a finished run started again: $out"
printf '[[run]]\nname = "x"\npreset = "nchain"\nset = ["low.nope=1"]\n' > "$tmp/bad-plan.toml"
err=$("$lesson" sweep --plan "$tmp/bad-plan.toml" --out "$tmp/bad-plan" 2>&1) && fail "sweep --plan took an unknown key"
grep -q "run 1 (x): unknown option 'low.nope'" <<<"$err" || fail "sweep --plan error: $err"
err=$("$lesson" sweep --plan "$tmp/bad-plan.toml" --out "$tmp/bad-plan" --lesson "$lesson" 2>&1) && fail "sweep --plan --lesson took an unknown key"
grep -q "run 1 (x) (checked with .*): error: unknown option 'low.nope'" <<<"$err" || fail "sweep --plan --lesson error: $err"
[ ! -e "$tmp/bad-plan/x" ] || fail "sweep --plan started a run of a bad plan"
"$lesson" plot "$tmp/sweep" --out "$tmp/coverage.png" --csv "$tmp/coverage.csv" >/dev/null
head -c 4 "$tmp/coverage.png" | grep -q PNG || fail "plot did not write a PNG"
head -1 "$tmp/coverage.csv" | grep -q '^label,episodes,seeds,mean,low,high$' || fail "plot --csv header: $(head -1 "$tmp/coverage.csv")"
# A label is one argument, commas and all; the curves file, never quoted, refuses one with a comma.
"$lesson" plot "$tmp/sweep/lesson-s0" --label "LESSON, seed 0" --out "$tmp/one.png" >/dev/null || fail "plot --label with a comma"
head -c 4 "$tmp/one.png" | grep -q PNG || fail "plot --label with a comma wrote no PNG"
if err=$("$lesson" plot "$tmp/sweep/lesson-s0" --label "LESSON, seed 0" --out "$tmp/two.png" --csv "$tmp/two.csv" 2>&1); then
  fail "plot --csv took a label with a comma"
fi
grep -q "the label 'LESSON, seed 0' holds a comma" <<<"$err" || fail "plot --csv error on a comma: $err"
echo "cli smoke: ok"
