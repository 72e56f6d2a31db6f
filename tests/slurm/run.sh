#!/usr/bin/env bash
# The Slurm executor against a real Slurm: a throw-away single-node cluster on localhost
# (munge, slurmctld, slurmd from Debian; no accounting, so no sacct), then
#   1. a campaign through `--executor slurm` and through the local pool: the same metrics, run
#      by run;
#   2. the smoke DEM campaign cancelled while its tasks run: no job left in squeue;
#   3. the orchestrator SIGKILLed while jobs are queued and running, then restarted: every run
#      done exactly once (one attempt each, no second submission of an adopted job);
#   4. `serve --executor slurm`: a campaign submitted over the API, the service stopped with
#      SIGTERM while tasks are queued (they stay), started again: done, each run once, the same
#      metrics as the local pool's;
#   5. a packing run longer than its 1-minute time limit: warned by sbatch --signal, it
#      checkpoints, exits and is submitted again as the same attempt until it is done, with the
#      result and final_state.data of an uninterrupted `spreadsense worker` run of its job file.
# SS_SLURM_FULL=1 adds the spreading smoke campaign to check 1 (a few minutes more).
# Nothing here waits a fixed time for something to happen: each step waits for the event it
# needs (a line in a file, a state in squeue, a count in the store), within a deadline. On a
# failure it prints the failing line, then what slurmctld, slurmd, munged, the jobs, the
# orchestrators and the service said.
# Usage: bash tests/slurm/run.sh BUILD_DIR   (as root: it installs packages, runs slurmd)
set -Eeuo pipefail
trap 'echo "slurm test: FAILED: ${BASH_SOURCE[0]##*/}:$LINENO: $BASH_COMMAND (exit $?)" >&2' ERR
build="${1:?usage: tests/slurm/run.sh BUILD_DIR}"
bin="$(cd "$build" && pwd)/spreadsense"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
[ -x "$bin" ] || { echo "slurm test: no spreadsense binary at $bin" >&2; exit 1; }
if [ "$(id -u)" != 0 ]; then
  echo "slurm test: skipped: needs root (it installs Slurm and runs slurmd)" >&2
  exit 77  # CTest's SKIP_RETURN_CODE
fi
t0=$(date +%s.%N)
# shellcheck source=cluster.sh
source "$here/cluster.sh"
slurm_cluster_install

export SLURM_TEST_DIR="$(mktemp -d /tmp/ss-slurm-test-XXXXXX)"
chmod 755 "$SLURM_TEST_DIR"
work="$SLURM_TEST_DIR/work"
mkdir -p "$work"
orchestrator_pid=""
serve_pid=""
reference_pid=""
# After a failure: the cluster's logs, then the jobs' own output (the newest task folders and
# Slurm's task-N.out), and the stderr of the orchestrators and of the service.
report_failure() {
  echo "slurm test: ---- what the cluster, the jobs and the orchestrators said" >&2
  slurm_cluster_report
  local f
  {
    for f in $(ls -td "$work"/*/*/attempt-* 2>/dev/null | head -n 4); do
      for g in slurm.json status.json stderr.log stdout.log; do
        [ -s "$f/$g" ] && { echo "---- ${f#"$work"/}/$g (last 10 lines)"; tail -n 10 "$f/$g"; }
      done
    done
    for f in $(ls -t "$work"/*/batches/*/task-*.out 2>/dev/null | head -n 4) \
      "$work"/*.err "$work"/serve-*.out "$work/r1.json" "$work/long-ref.log"; do
      [ -s "$f" ] && { echo "---- ${f#"$work"/} (last 20 lines)"; tail -n 20 "$f"; }
    done
  } >&2 || true
}
cleanup() {
  local rc=$?
  trap - ERR
  set +e
  [ -n "$serve_pid" ] && kill -9 "$serve_pid" 2>/dev/null || true
  [ -n "$orchestrator_pid" ] && kill -9 "$orchestrator_pid" 2>/dev/null || true
  [ -n "$reference_pid" ] && kill -9 "$reference_pid" 2>/dev/null || true
  if [ "$rc" != 0 ] && [ -d "$work" ]; then report_failure; fi
  slurm_cluster_stop
  if [ "${SS_SLURM_KEEP:-0}" = 1 ]; then
    echo "slurm test: kept $SLURM_TEST_DIR"
  else
    rm -rf "$SLURM_TEST_DIR"
  fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM  # so that the EXIT trap stops the daemons
slurm_cluster_start
export SS_SLURM_BIN="$(dirname "$(command -v sbatch)")"

fail() { echo "slurm test: FAILED: $*" >&2; exit 1; }
jobs_in_queue() { squeue --noheader --array --format=%i | wc -l; }  # one line per task
since() { python3 -c "import time,sys; print(f'{time.time()-float(sys.argv[1]):.1f}')" "$1"; }

# An instant function campaign: 3 factors x 3 levels OAT, 2 replicates (new generations).
cat > "$work/fn.json" <<'JSON'
{"name": "slurm-test-ishigami",
 "base": {"preset": "function", "overrides": {"noise_std": 0.25}},
 "factors": [{"param": "x1", "levels": [-3, 0, 3]}, {"param": "x2", "levels": [-3, 0, 3]},
             {"param": "x3", "levels": [-3, 0, 3]}],
 "design": {"type": "oat"},
 "replicates": {"new_generation": 2},
 "metrics": ["y"],
 "limits": {"max_runs": 100, "run_timeout_s": 60, "max_attempts": 2}}
JSON

# Per-run metrics and attempts of a store, as JSON {hash: {"attempts": N, "metrics": {...}}}.
dump_runs() {
  python3 - "$1" <<'PY'
import json, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
out = {}
for h, status, attempts in db.execute("SELECT hash, status, attempts FROM runs"):
    out[h] = {"status": status, "attempts": attempts, "metrics": {}}
for h, k, v in db.execute("SELECT run_hash, key, value FROM metrics"):
    out[h]["metrics"][k] = v
print(json.dumps(out, sort_keys=True))
PY
}

# Every run done, launched once, and submitted to Slurm once (the manifests' lines).
check_exactly_once() {  # store shared_dir
  python3 - "$(dump_runs "$1")" "$2" "$1" <<'PY' || fail "runs not exactly once"
import glob, json, sqlite3, sys
runs = json.loads(sys.argv[1])
assert all(r["status"] == "done" for r in runs.values()), runs
attempts = sorted({r["attempts"] for r in runs.values()})
assert attempts == [1], ("every run launched once", attempts)
lines = sum(len(open(m).read().splitlines()) for m in glob.glob(sys.argv[2] + "/batches/*/manifest"))
assert lines == len(runs), ("tasks submitted", lines, "runs", len(runs))
db = sqlite3.connect(sys.argv[3])
resumed = [m for (m,) in db.execute("SELECT message FROM events WHERE kind='campaign_resumed'")]
assert resumed and " 0 adopted" not in resumed[-1], resumed
print(f"  {len(runs)} runs done, one attempt each, {lines} tasks submitted in all; {resumed[-1]}")
PY
}

compare_stores() {  # slurm.db local.db
  python3 - "$(dump_runs "$1")" "$(dump_runs "$2")" <<'PY'
import json, sys
a, b = json.loads(sys.argv[1]), json.loads(sys.argv[2])
assert set(a) == set(b), ("different runs", sorted(set(a) ^ set(b)))
for h in a:
    # A DEM run may end unstable (exit 3, recorded with its metrics): the same on both sides.
    assert a[h]["status"] == b[h]["status"] and a[h]["status"] in ("done", "unstable"), \
        (h, a[h]["status"], b[h]["status"])
    assert a[h]["metrics"] == b[h]["metrics"], (h, a[h]["metrics"], b[h]["metrics"])
unstable = sum(r["status"] == "unstable" for r in a.values())
print(f"  {len(a)} runs ({unstable} unstable on both), identical metrics "
      f"({sum(len(r['metrics']) for r in a.values())} values)")
PY
}

echo "== 1. the same campaign through Slurm and through the local pool"
t=$(date +%s.%N)
"$bin" campaign run "$work/fn.json" --db "$work/slurm.db" --executor slurm \
  --slurm-dir "$work/shared" --slurm-throttle 2 --slurm-partition debug --json > "$work/s.json"
ts=$(since "$t")
"$bin" campaign run "$work/fn.json" --db "$work/local.db" --workers 2 --json > "$work/l.json"
grep -q '"status":"done"' "$work/s.json" || fail "slurm campaign: $(cat "$work/s.json")"
compare_stores "$work/slurm.db" "$work/local.db"
echo "  slurm campaign took $ts s"
[ "$(jobs_in_queue)" = 0 ] || fail "jobs left in squeue after a finished campaign"
if [ "${SS_SLURM_FULL:-0}" = 1 ]; then
  smoke="$here/../../experiments/campaigns/reference-oat-smoke.json"
  "$bin" campaign run "$smoke" --db "$work/smoke-slurm.db" --executor slurm \
    --slurm-dir "$work/smoke-shared" --json > "$work/ss.json"
  "$bin" campaign run "$smoke" --db "$work/smoke-local.db" --workers 2 --json > "$work/sl.json"
  compare_stores "$work/smoke-slurm.db" "$work/smoke-local.db"
fi

echo "== 2. cancel the smoke DEM campaign while its tasks run"
t=$(date +%s.%N)
"$bin" campaign run "$here/../../experiments/campaigns/reference-oat-smoke.json" \
  --db "$work/cancel.db" --executor slurm --slurm-dir "$work/cancel-shared" --json \
  > "$work/cancel.json" 2> "$work/cancel.err" &
orchestrator_pid=$!
# Cancel once a worker is inside its run: its first line ("start") comes after its SIGTERM
# handler is in place. Squeue's RUNNING alone may come before the worker has even started.
started_workers() { cat "$work"/cancel-shared/*/attempt-*/stdout.log 2>/dev/null | grep -c '"event":"start"' || true; }
tw=$SECONDS
while [ "$(started_workers)" -lt 1 ] && [ $((SECONDS - tw)) -lt 60 ]; do sleep 0.2; done
[ "$(started_workers)" -ge 1 ] || fail "no worker started within 60 s"
running=$(squeue --noheader --states=RUNNING --format=%i | wc -l)
queued=$(jobs_in_queue)
"$bin" campaign cancel --db "$work/cancel.db" 1 > /dev/null
tc=$(date +%s.%N)
wait "$orchestrator_pid" || true
echo "  the orchestrator stopped $(since "$tc") s after the cancel"
orchestrator_pid=""
grep -q '"status":"cancelled"' "$work/cancel.json" || fail "not cancelled: $(cat "$work/cancel.json")"
left=$(jobs_in_queue)
echo "  ($(since "$t") s) $running running and $queued queued/running tasks before the cancel; $left in squeue after"
[ "$left" = 0 ] || { squeue; fail "$left jobs left in squeue after the cancel"; }
# The running workers got SIGTERM: they exited with the worker's "cancelled" code, 4.
python3 - "$work/cancel-shared" <<'PY' || fail "no worker reported its cancellation"
import glob, json, sys
codes = [json.load(open(p))["exit_code"] for p in glob.glob(sys.argv[1] + "/*/attempt-*/status.json")]
assert 4 in codes, codes
print(f"  status files: exit codes {sorted(codes)} (4: stopped by SIGTERM)")
PY

echo "== 3. SIGKILL the orchestrator mid-campaign, restart it"
t=$(date +%s.%N)
# One task at a time, so that the campaign is still queued on the cluster when it is killed.
sed 's/slurm-test-ishigami/slurm-test-restart/' "$work/fn.json" > "$work/restart.json"
args=(campaign run "$work/restart.json" --db "$work/restart.db" --executor slurm
      --slurm-dir "$work/restart-shared" --slurm-throttle 1 --json)
"$bin" "${args[@]}" > "$work/r1.json" 2>&1 &
orchestrator_pid=$!
done_runs=0
for _ in $(seq 1 240); do
  done_runs=$(python3 -c "
import sqlite3,sys
try: print(sqlite3.connect(sys.argv[1]).execute(\"SELECT count(*) FROM runs WHERE status='done'\").fetchone()[0])
except Exception: print(0)" "$work/restart.db")
  [ "$done_runs" -ge 3 ] && break
  sleep 0.25
done
kill -9 "$orchestrator_pid"
wait "$orchestrator_pid" 2>/dev/null || true
orchestrator_pid=""
in_queue=$(jobs_in_queue)
echo "  ($(since "$t") s) killed with $done_runs runs done and $in_queue tasks in squeue"
[ "$in_queue" -ge 1 ] || fail "nothing was left on the cluster to adopt"
sleep 2  # the cluster goes on without an orchestrator
"$bin" "${args[@]}" > "$work/r2.json"
grep -q '"status":"done"' "$work/r2.json" || fail "restarted campaign: $(cat "$work/r2.json")"
check_exactly_once "$work/restart.db" "$work/restart-shared"
[ "$(jobs_in_queue)" = 0 ] || fail "jobs left in squeue"
echo "  ($(since "$t") s) restarted campaign done"

echo "== 4. serve --executor slurm: SIGTERM with tasks queued, start again"
t=$(date +%s.%N)
serve_args=(serve --db "$work/serve.db" --port 0 --executor slurm --slurm-dir "$work/serve-shared"
            --slurm-throttle 1)
# Each start has its own output file, made before the service starts: the shell's redirection
# happens in the started process, so the file may not exist yet when this reads it, and a
# second start must not read the first one's address.
serve_starts=0
start_serve() {
  serve_starts=$((serve_starts + 1))
  local out="$work/serve-$serve_starts.out" t0=$SECONDS
  : > "$out"
  "$bin" "${serve_args[@]}" > "$out" 2>> "$work/serve.err" &
  serve_pid=$!
  url=""
  while [ $((SECONDS - t0)) -lt 30 ]; do
    url=$(sed -n 's|^spreadsense serve: dashboard at \(http://[^/]*\)/$|\1|p' "$out")
    [ -n "$url" ] && return 0
    kill -0 "$serve_pid" 2>/dev/null || fail "serve exited before it printed its address"
    sleep 0.1
  done
  fail "serve printed no address within 30 s"
}
start_serve
# HTTP by python3's urllib (a dependency already; curl is not installed by scripts/setup.sh).
# post URL BODY_FILE OUT_FILE: prints the status code, writes the answer's body to OUT_FILE.
post() {
  python3 - "$1" "$2" "$3" <<'PY'
import sys, urllib.error, urllib.request
url, body, out = sys.argv[1:]
req = urllib.request.Request(url, data=open(body, "rb").read(), method="POST",
                             headers={"Content-Type": "application/json"})
try:
    r = urllib.request.urlopen(req, timeout=30)
except urllib.error.HTTPError as e:
    r = e
open(out, "wb").write(r.read())
print(r.status if hasattr(r, "status") else r.code)
PY
}
code=$(post "$url/api/campaigns" "$work/fn.json" "$work/post.json")
[ "$code" = 201 ] || fail "POST /api/campaigns: $code $(cat "$work/post.json")"
id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["id"])' "$work/post.json")
campaign_field() {
  python3 -c "import json,sys,urllib.request; print(json.load(urllib.request.urlopen(sys.argv[1], timeout=30))[sys.argv[2]])" \
    "$url/api/campaigns/$id" "$1"
}
for _ in $(seq 1 240); do
  [ "$(campaign_field done)" -ge 2 ] && break
  sleep 0.25
done
kill -TERM "$serve_pid"
wait "$serve_pid" || fail "serve did not stop cleanly on SIGTERM"
serve_pid=""
in_queue=$(jobs_in_queue)
echo "  ($(since "$t") s) stopped with tasks in squeue: $in_queue"
[ "$in_queue" -ge 1 ] || fail "nothing was left on the cluster to adopt"
start_serve
for _ in $(seq 1 240); do
  [ "$(campaign_field status)" = done ] && break
  sleep 0.25
done
[ "$(campaign_field status)" = done ] || fail "campaign not done after the restart"
kill -TERM "$serve_pid"
wait "$serve_pid" || true
serve_pid=""
check_exactly_once "$work/serve.db" "$work/serve-shared"
compare_stores "$work/serve.db" "$work/local.db"
[ "$(jobs_in_queue)" = 0 ] || fail "jobs left in squeue"
echo "  ($(since "$t") s) done"

echo "== 5. past the time limit: warned, checkpointed, submitted again as the same attempt"
t=$(date +%s.%N)
# One packing run of about 50 CPU-seconds under a 1-minute limit (run_timeout_s 60). slurmctld
# sends --signal's warning at its first 30-second check at which the end is within sig_time +
# 30 s (job_mgr.c, send_job_warn_signal): with 28 s, 2 to 32 s after a try starts, so every try
# but the last is warned while its worker runs. Each try checkpoints on the warning and exits
# cancelled (exit 4, Slurm FAILED); the executor submits the next as the same attempt.
cat > "$work/long.json" <<'JSON'
{"name": "slurm-test-time-limit",
 "base": {"preset": "packing", "overrides": {"settle_time_s": 0.02}},
 "factors": [{"param": "ke_threshold_J", "levels": [0]}],
 "design": {"type": "full_factorial"},
 "metrics": ["packing_fraction"],
 "limits": {"max_runs": 1, "run_timeout_s": 60, "max_attempts": 2}}
JSON
"$bin" campaign run "$work/long.json" --db "$work/long.db" --executor slurm \
  --slurm-dir "$work/long-shared" --slurm-signal-s 28 --json > "$work/long.out" \
  2> "$work/long.err" &
orchestrator_pid=$!
# The uninterrupted reference, alongside (the machine's second core): the same job file, the
# same thread count, no checkpoints.
job=""
for _ in $(seq 1 300); do
  job=$(ls "$work"/long-shared/*/job.json 2>/dev/null | head -n 1 || true)
  [ -n "$job" ] && break
  sleep 0.1
done
[ -n "$job" ] || fail "the campaign wrote no job file within 30 s"
OMP_WAIT_POLICY=passive "$bin" worker --job "$job" --out "$work/long-ref" --threads 1 \
  > "$work/long-ref.log" 2>&1 &
reference_pid=$!
wait "$orchestrator_pid" || fail "the time-limit campaign: $(cat "$work/long.out")"
orchestrator_pid=""
wait "$reference_pid" || fail "the reference run failed"
reference_pid=""
grep -q '"status":"done"' "$work/long.out" || fail "not done: $(cat "$work/long.out")"
python3 - "$work/long.db" "$(dirname "$job")" "$work/long-ref" <<'PY' || fail "time-limit case"
import json, os, sqlite3, sys
db, run_dir, ref = sys.argv[1:]
runs = sqlite3.connect(db).execute("SELECT status, attempts FROM runs").fetchall()
assert runs == [("done", 1)], ("one run, done in its first attempt", runs)
events = [m for (m,) in sqlite3.connect(db).execute(
    "SELECT message FROM events WHERE kind='run_resumed'")]
assert events, "no run_resumed event"
attempt = os.path.join(run_dir, "attempt-1")
record = json.load(open(os.path.join(attempt, "slurm.json")))
tries = record["earlier_tries"]
assert tries, ("the run finished before its first warning: make it longer (settle_time_s)",
               record)
assert record["try"] == len(tries) + 1, record
for n, t in enumerate(tries, 1):
    assert t["try"] == n and t["time_limit_signal"] and t["exit_code"] == 4, t
    assert t["checkpoint_step_at_end"] > (t["checkpoint_step_at_submit"] or -1), t
    assert os.path.exists(os.path.join(attempt, f"try-{n}.stdout.log")), n
last = tries[-1]["checkpoint_step_at_end"]
assert f"resumed from step {last}" in events[-1], (events, last)
assert not os.path.exists(os.path.join(run_dir, "checkpoints")), "checkpoints not removed"
mine, theirs = (json.load(open(os.path.join(d, "result.json"))) for d in (attempt, ref))
timings = mine.pop("timings"), theirs.pop("timings")
assert mine == theirs, "results differ (timings aside)"
same = open(os.path.join(attempt, "final_state.data"), "rb").read() == \
    open(os.path.join(ref, "final_state.data"), "rb").read()
assert same, "final_state.data differs"
print(f"  {len(tries) + 1} tries of attempt 1: "
      + ", ".join(f"{t['slurm_job']} warned after {t['wall_s']:.0f} s, checkpoint at step "
                  f"{t['checkpoint_step_at_end']}" for t in tries)
      + f"; the last resumed from step {last}")
print(f"  result and final_state.data identical to the uninterrupted run "
      f"({timings[1]['steps']} steps, {timings[1]['cpu_time_s']:.0f} s CPU)")
PY
[ "$(jobs_in_queue)" = 0 ] || fail "jobs left in squeue"
echo "  ($(since "$t") s) done"

python3 -c "import time,sys; print(f'slurm test: ok ({time.time()-float(sys.argv[1]):.0f} s)')" "$t0"
