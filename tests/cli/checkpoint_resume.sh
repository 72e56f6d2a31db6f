#!/usr/bin/env bash
# `spreadsense sim --checkpoint` end to end on spreading-smoke: a run stopped again and again by
# SIGTERM (each stop writes a checkpoint and ends the run as cancelled) and resumed until it
# completes, a run stopped in the settle phase, and a run killed with SIGKILL whose newest
# checkpoint is then damaged, all end with the result.json (timings aside) and final_state.data
# of a run never stopped, byte for byte. A checkpoint of another thread count is skipped with a
# message. At 2 threads, on spreading-smoke made wide enough to pass the 2 000 particles at
# which a run uses its second thread: stopped in the rest and in the sweep, resumed, the same.
#   tests/cli/checkpoint_resume.sh BUILD/spreadsense     exit status 0 when all of it holds
set -uo pipefail
bin="${1:?usage: tests/cli/checkpoint_resume.sh PATH/TO/spreadsense}"
tmp="$(mktemp -d /tmp/ss-checkpoint.XXXXXX)"
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
failed=0
fail() { echo "FAIL: $*"; failed=1; }

"$bin" scene --preset spreading-smoke > smoke.json || exit 1
"$bin" sim smoke.json --out straight --quiet > /dev/null || fail "the uninterrupted run"

# same REF OUT: OUT's result.json without timings and final_state.data equal to REF's
same() {
  python3 - "$1/result.json" "$2/result.json" <<'PY' || fail "$2: result.json differs from $1's"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for j in (a, b):
    j.pop("timings", None)
sys.exit(0 if a == b else 1)
PY
  cmp -s "$1/final_state.data" "$2/final_state.data" || fail "$2: final_state.data differs from $1's"
}

# phases SCENE RUN: "steps rest_end settle_start particles" of an uninterrupted run, from its
# own figures (the rest lasts rest_end_time_ms, the settle the scene's settle_time_ms).
phases() {
  python3 - "$1" "$2/result.json" <<'PY'
import json, sys
scene, r = (json.load(open(p)) for p in sys.argv[1:])
t = r["timings"]
print(t["steps"], round(r["metrics"]["rest_end_time_ms"] * 1e-3 / t["dt_s"]),
      t["steps"] - round(scene["settle_time_ms"] * 1e-3 / t["dt_s"]), t["particles"])
PY
}

# newest_step DIR: the step of the newest checkpoint in DIR (empty if none)
newest_step() {
  ls "$1" 2> /dev/null | sed -n 's/^checkpoint-step-0*\([0-9][0-9]*\)\.ssckpt$/\1/p' | sort -n | tail -1
}

# term_past DIR STEP PID: SIGTERM to PID once DIR holds a checkpoint of STEP or later; then
# waits for PID and fails unless it ended as cancelled.
term_past() {
  while kill -0 "$3" 2> /dev/null; do
    [ "$(newest_step "$1")" -ge "$2" ] 2> /dev/null && break
    sleep 0.02
  done
  kill -TERM "$3" 2> /dev/null
  wait "$3"
  local rc=$?
  [ "$rc" = 4 ] || fail "the run stopped past step $2 exited with $rc, not 4 (cancelled)"
}

read -r steps rest_end settle_start _ <<< "$(phases smoke.json straight)"

# Stopped by SIGTERM after each second of wall time, up to 12 times (each resume continues from
# the checkpoint the stop wrote), then left to complete: however slow a busy machine makes the
# run, it ends.
stops=0
rc=4
for attempt in $(seq 1 12); do
  "$bin" sim smoke.json --out stopped --quiet --checkpoint ck --checkpoint-every-steps 4000 \
    > /dev/null 2>> stopped.err &
  pid=$!
  sleep 1
  kill -TERM "$pid" 2> /dev/null
  wait "$pid"
  rc=$?
  [ "$rc" = 0 ] && break
  [ "$rc" = 4 ] || { fail "a stopped run exited with $rc, not 4 (cancelled)"; break; }
  stops=$((stops + 1))
done
if [ "$rc" = 4 ]; then
  "$bin" sim smoke.json --out stopped --quiet --checkpoint ck --checkpoint-every-steps 4000 \
    > /dev/null 2>> stopped.err || fail "the run resumed after $stops stops did not complete"
fi
echo "stopped $stops times, then completed; resumed at:" \
  "$(grep -o 'step [0-9]*' stopped.err | tr '\n' ' ') of $steps (rest until $rest_end, settle from $settle_start)"
[ "$stops" -ge 2 ] || fail "expected at least two stops (the run finished in under 2 s?)"
grep -q "resuming from ck/checkpoint-step-" stopped.err || fail "no resume was reported"
same straight stopped

# Stopped in the settle: SIGTERM once a checkpoint of the settle exists (pause points there are
# 200 steps apart, checkpoints 1000).
"$bin" sim smoke.json --out settled --quiet --checkpoint ck3 --checkpoint-every-steps 1000 \
  > /dev/null 2> /dev/null &
term_past ck3 "$settle_start" $!
"$bin" sim smoke.json --out settled --quiet --checkpoint ck3 > /dev/null 2> settled.err ||
  fail "the run resumed in the settle"
grep -o "resuming from .*" settled.err
resumed="$(sed -n 's/.*resuming from .*(step \([0-9]*\)).*/\1/p' settled.err)"
[ "${resumed:-0}" -ge "$settle_start" ] || fail "resumed at step ${resumed:-none}, before the settle ($settle_start)"
same straight settled

# SIGKILL (no checkpoint on the way out), then the newest checkpoint damaged: the previous one
# is used.
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 --checkpoint-every-steps 3000 \
  > /dev/null 2> killed.err &
pid=$!
# Two complete checkpoints (a NAME.tmp.PID of a write in progress does not count).
for _ in $(seq 1 600); do
  [ "$(ls ck2 2> /dev/null | grep -c '\.ssckpt$')" -ge 2 ] && break
  sleep 0.1
done
kill -KILL "$pid" 2> /dev/null
wait "$pid" 2> /dev/null
newest="$(ls ck2/*.ssckpt | sort | tail -1)"
[ -n "$newest" ] || fail "no checkpoint written before the kill"
printf 'XXXX' | dd of="$newest" bs=1 seek=200 conv=notrunc status=none
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 --threads 2 > /dev/null 2> other.err &
pid=$!
for _ in $(seq 1 600); do  # until it has looked at both checkpoints
  grep -q "this run uses 2" other.err && break
  kill -0 "$pid" 2> /dev/null || break
  sleep 0.1
done
kill -KILL "$pid" 2> /dev/null
wait "$pid" 2> /dev/null
grep -q "1 threads, this run uses 2" other.err || fail "a checkpoint of 1 thread was not skipped at 2"
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 > /dev/null 2> killed.err ||
  fail "the resumed run after SIGKILL"
grep -q "checksum mismatch" killed.err || fail "the damaged checkpoint was not reported"
grep -q "resuming from" killed.err || fail "no fallback to the previous checkpoint"
same straight killed

# 2 threads. spreading-smoke twice as wide (2437 particles), blade at 100 mm/s, time step 0.3 of
# the Rayleigh time, 4 ms rest, 1 ms settle: about 23 500 steps. Stopped in the rest (all
# particles there) and early in the sweep, before much powder has left the plate.
python3 - smoke.json > wide.json <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s.update(width_um=400.0, blade_speed_mm_s=100.0, dt_fraction=0.3, rest_time_ms=4.0, settle_time_ms=1.0)
print(json.dumps(s))
PY
wide_t0=$SECONDS
export OMP_WAIT_POLICY=passive  # spinning threads on a busy 2-core machine are very slow
"$bin" sim wide.json --out wide-straight --threads 2 --quiet > /dev/null ||
  fail "the uninterrupted run at 2 threads"
read -r wsteps wrest_end wsettle_start wparticles <<< "$(phases wide.json wide-straight)"
[ "$wparticles" -ge 2000 ] ||
  fail "the 2-thread scene has $wparticles particles, fewer than the 2000 a second thread needs"
first=$((wrest_end / 2))
second=$((wrest_end + (wsettle_start - wrest_end) / 4))
"$bin" sim wide.json --out wide-stopped --threads 2 --quiet --checkpoint ck4 \
  --checkpoint-every-steps 1000 > /dev/null 2>> wide.err &
term_past ck4 "$first" $!
"$bin" sim wide.json --out wide-stopped --threads 2 --quiet --checkpoint ck4 \
  --checkpoint-every-steps 1000 > /dev/null 2>> wide.err &
term_past ck4 "$second" $!
"$bin" sim wide.json --out wide-stopped --threads 2 --quiet --checkpoint ck4 > /dev/null 2>> wide.err ||
  fail "the 2-thread run resumed to its end"
read -r r1 r2 <<< "$(sed -n 's/.*resuming from .*(step \([0-9]*\)).*/\1/p' wide.err | tr '\n' ' ')"
echo "2 threads, $wparticles particles, $wsteps steps (rest until $wrest_end, settle from" \
  "$wsettle_start): stopped at steps ${r1:-none} and ${r2:-none}; $((SECONDS - wide_t0)) s"
[ "${r1:-0}" -ge "$first" ] && [ "${r1:-0}" -lt "$wrest_end" ] || fail "the first stop was not in the rest"
[ "${r2:-0}" -ge "$second" ] && [ "${r2:-0}" -lt "$wsettle_start" ] || fail "the second stop was not in the sweep"
same wide-straight wide-stopped

[ "$failed" = 0 ] && echo "checkpoint_resume: all checks passed"
exit "$failed"
