#!/usr/bin/env bash
# Runs tests while `stress-ng --cpu N` keeps the machine busy, N times each, and counts the
# failures: the check for races that an idle machine hides (a busy workstation or CI runner
# does not hide them). Each failing run's output is kept.
#   tests/under_load.sh [--cpu N] [--times N] [--logs DIR] BUILD_DIR [TEST ...]
# TEST is SUITE:FILTER (a GoogleTest binary of BUILD_DIR/tests and a --gtest_filter, run with
# --gtest_repeat=N in one process) or ctest:NAME (one CTest test, run N times). Without a TEST
# the whole CTest suite runs N times (default 1). Defaults: --cpu 2, --times 200 with TESTs.
# Be kind to a shared machine: `nice -n 5 tests/under_load.sh ...` (the load is niced with it).
# Example: tests/under_load.sh build orchestrator_tests:CampaignRun.Cancelling* ctest:slurm_cluster
# Exit status: 0 when nothing failed, 1 otherwise.
set -euo pipefail
cpu=2
times=""
logs=""
while [ $# -gt 0 ]; do
  case "$1" in
    --cpu) cpu="$2"; shift 2 ;;
    --times) times="$2"; shift 2 ;;
    --logs) logs="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    -*) echo "under_load: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
build="${1:?usage: tests/under_load.sh [--cpu N] [--times N] [--logs DIR] BUILD_DIR [TEST ...]}"
shift
build="$(cd "$build" && pwd)"
tests=("$@")
[ -n "$times" ] || { [ ${#tests[@]} -gt 0 ] && times=200 || times=1; }
[[ "$cpu" =~ ^[0-9]+$ && "$times" =~ ^[1-9][0-9]*$ ]] || { echo "under_load: --cpu and --times take integers" >&2; exit 2; }
logs="${logs:-$build/under_load}"
mkdir -p "$logs"
command -v stress-ng >/dev/null || { echo "under_load: stress-ng is missing (scripts/setup.sh installs it)" >&2; exit 2; }

load_pid=""
stop_load() { [ -n "$load_pid" ] && kill "$load_pid" 2>/dev/null && wait "$load_pid" 2>/dev/null; load_pid=""; true; }
trap stop_load EXIT
trap 'exit 130' INT TERM
if [ "$cpu" -gt 0 ]; then
  stress-ng --cpu "$cpu" --timeout 0 --quiet &
  load_pid=$!
fi
loadavg() { cut -d' ' -f1-3 /proc/loadavg; }
echo "under_load: stress-ng --cpu $cpu (pid ${load_pid:-none}); load average $(loadavg)"

failed_total=0
report() {  # name failures runs seconds
  echo "under_load: $1: $2 of $3 runs failed ($4 s; load average $(loadavg))"
  failed_total=$((failed_total + $2))
}

run_gtest() {  # SUITE FILTER
  local bin="$build/tests/$1" log t0=$SECONDS
  log="$logs/$1.$(echo "$2" | tr -c 'A-Za-z0-9._-' '_').log"
  [ -x "$bin" ] || { echo "under_load: no test binary $bin" >&2; exit 2; }
  "$bin" --gtest_filter="$2" --gtest_repeat="$times" > "$log" 2>&1 || true
  # One "[  FAILED  ] Name (N ms)" line per failed test per iteration (the summary has no time).
  local failures iterations
  failures=$(grep -cE '^\[  FAILED  \] .* \([0-9]+ ms\)$' "$log" || true)
  iterations=$(grep -c '^Repeating all tests' "$log" || true)
  [ "$times" = 1 ] && iterations=1
  [ "$iterations" = "$times" ] || echo "under_load: $1:$2 ran $iterations of $times iterations (crashed?); see $log" >&2
  [ "$iterations" = "$times" ] || failures=$((failures + 1))
  report "$1:$2" "$failures" "$times" "$((SECONDS - t0))"
  [ "$failures" = 0 ] || echo "under_load:   failing output: $log"
}

run_ctest() {  # NAME ('' = the whole suite)
  local name="$1" label="${1:-ctest}" failures=0 i t0=$SECONDS
  local args=(--test-dir "$build" --output-on-failure -j"$(nproc)")
  [ -n "$name" ] && args+=(-R "^${name}\$")
  for i in $(seq 1 "$times"); do
    local log="$logs/$label.$i.log" t1=$SECONDS
    if ctest "${args[@]}" > "$log" 2>&1 && ! grep -q 'No tests were found' "$log"; then
      rm -f "$log"
      echo "under_load:   $label run $i passed ($((SECONDS - t1)) s)"
    else
      failures=$((failures + 1))
      echo "under_load:   $label run $i FAILED ($((SECONDS - t1)) s): $log"
    fi
  done
  report "$label" "$failures" "$times" "$((SECONDS - t0))"
}

if [ ${#tests[@]} -eq 0 ]; then
  run_ctest ""
fi
for t in "${tests[@]}"; do
  case "$t" in
    ctest:*) run_ctest "${t#ctest:}" ;;
    *:*) run_gtest "${t%%:*}" "${t#*:}" ;;
    *) echo "under_load: a TEST is SUITE:FILTER or ctest:NAME, not '$t'" >&2; exit 2 ;;
  esac
done
[ "$failed_total" = 0 ]
