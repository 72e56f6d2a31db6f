#!/usr/bin/env bash
# `spreadsense sim --checkpoint` end to end on spreading-smoke: a run stopped again and again by
# SIGTERM (each stop writes a checkpoint and ends the run as cancelled) and resumed until it
# completes, and a run killed with SIGKILL whose newest checkpoint is then damaged, both end
# with the result.json (timings aside) and final_state.data of a run never stopped, byte for
# byte. A checkpoint of another thread count is skipped with a message.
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

# same OUT: result.json without timings and final_state.data equal to the straight run's
same() {
  python3 - straight/result.json "$1/result.json" <<'PY' || fail "$1: result.json differs"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for j in (a, b):
    j.pop("timings", None)
sys.exit(0 if a == b else 1)
PY
  cmp -s straight/final_state.data "$1/final_state.data" || fail "$1: final_state.data differs"
}

# Stopped by SIGTERM every second of wall time until a run completes (each resume continues
# from the checkpoint the stop wrote).
stops=0
for attempt in $(seq 1 60); do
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
echo "stopped $stops times, then completed; resumed at:" \
  "$(grep -o 'step [0-9]*' stopped.err | tr '\n' ' ') of 68121 (rest until 11628, settle from ~62300)"
[ "$stops" -ge 2 ] || fail "expected at least two stops (the run finished in under 2 s?)"
grep -q "resuming from ck/checkpoint-step-" stopped.err || fail "no resume was reported"
same stopped

# Stopped in the settle (from about step 62300): SIGTERM once a checkpoint past 63000 exists.
"$bin" sim smoke.json --out settled --quiet --checkpoint ck3 --checkpoint-every-steps 1000 \
  > /dev/null 2> /dev/null &
pid=$!
while kill -0 "$pid" 2> /dev/null; do
  ls ck3 2> /dev/null | grep -q "checkpoint-step-0*6[3-9][0-9][0-9][0-9]\." && break
  sleep 0.05
done
kill -TERM "$pid" 2> /dev/null
wait "$pid"
[ "$?" = 4 ] || fail "the run stopped in the settle did not end as cancelled"
"$bin" sim smoke.json --out settled --quiet --checkpoint ck3 > /dev/null 2> settled.err ||
  fail "the run resumed in the settle"
grep -o "resuming from .*" settled.err
same settled

# SIGKILL (no checkpoint on the way out), then the newest checkpoint damaged: the previous one
# is used.
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 --checkpoint-every-steps 3000 \
  > /dev/null 2> killed.err &
pid=$!
for _ in $(seq 1 200); do
  [ "$(ls ck2 2> /dev/null | grep -c ssckpt)" -ge 2 ] && break
  sleep 0.1
done
kill -KILL "$pid" 2> /dev/null
wait "$pid" 2> /dev/null
newest="$(ls ck2/*.ssckpt | sort | tail -1)"
[ -n "$newest" ] || fail "no checkpoint written before the kill"
printf 'XXXX' | dd of="$newest" bs=1 seek=200 conv=notrunc status=none
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 --threads 2 > /dev/null 2> other.err &
pid=$!
sleep 0.5
kill -KILL "$pid" 2> /dev/null
wait "$pid" 2> /dev/null
grep -q "1 threads, this run uses 2" other.err || fail "a checkpoint of 1 thread was not skipped at 2"
"$bin" sim smoke.json --out killed --quiet --checkpoint ck2 > /dev/null 2> killed.err ||
  fail "the resumed run after SIGKILL"
grep -q "checksum mismatch" killed.err || fail "the damaged checkpoint was not reported"
grep -q "resuming from" killed.err || fail "no fallback to the previous checkpoint"
same killed

[ "$failed" = 0 ] && echo "checkpoint_resume: all checks passed"
exit "$failed"
