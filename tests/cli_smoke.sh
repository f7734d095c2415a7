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

# Errors: non-zero exit and a message that lists the valid choices.
if err=$("$lesson" env show ant-mazes 2>&1); then fail "unknown env accepted"; fi
grep -q "ant-fourrooms" <<<"$err" || fail "unknown env error does not list the valid names: $err"
if err=$("$lesson" env rollout ant-maze --option reset_noise=1 2>&1); then fail "unknown option accepted"; fi
grep -q "reset_noise_scale" <<<"$err" || fail "unknown option error does not list the valid keys: $err"
if "$lesson" env rollout ant-maze --bogus >/dev/null 2>&1; then fail "unknown flag accepted"; fi
echo "cli smoke: ok"
