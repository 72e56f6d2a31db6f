#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) into their own build folder, replays
# every saved regression input, then fuzzes each parser for SECONDS from the checked-in corpus.
# Any crash, sanitizer report, leak, timeout (> 10 s on one input) or out-of-memory fails it.
# Usage: tests/fuzz/run.sh [SECONDS per target, default 60] [BUILD_DIR, default build-fuzz]
# New crashing inputs land in BUILD_DIR/artifacts/NAME/; copy one into
# tests/fuzz/regressions/NAME/ once its bug is fixed, so every later run replays it.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
secs="${1:-60}"
build="${2:-$root/build-fuzz}"
case "$secs" in ''|*[!0-9]*) echo "fuzz: SECONDS must be a whole number, got '$secs'" >&2; exit 2;; esac
targets=(campaign_spec scene calibration_spec lammps_data)

# clang and its fuzzer/sanitizer runtimes (scripts/setup.sh lists them too).
if ! command -v clang++-14 >/dev/null 2>&1 ||
   ! dpkg-query -W -f='${Status}' libclang-rt-14-dev 2>/dev/null | grep -q "install ok installed" ||
   ! dpkg-query -W -f='${Status}' libomp-14-dev 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""; [ "$(id -u)" != 0 ] && SUDO="sudo"
  echo "fuzz: installing clang-14, libclang-rt-14-dev, libomp-14-dev"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    clang-14 libclang-rt-14-dev libomp-14-dev
fi

launcher=()
command -v ccache >/dev/null 2>&1 && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S "$root/tests/fuzz" -B "$build" -G Ninja -DCMAKE_CXX_COMPILER=clang++-14 \
      -DCMAKE_BUILD_TYPE=None "${launcher[@]}" >/dev/null
cmake --build "$build" -j"$(nproc 2>/dev/null || echo 2)" \
      $(printf ' --target fuzz_%s' "${targets[@]}")

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
summary=()
status=0
for t in "${targets[@]}"; do
  bin="$build/fuzz_$t"
  # 1. Regressions: inputs that once crashed a parser must now be handled.
  mapfile -t saved < <(find "$root/tests/fuzz/regressions/$t" -type f ! -name '.*' 2>/dev/null | sort)
  if [ ${#saved[@]} -gt 0 ]; then
    if ! "$bin" -timeout=10 -rss_limit_mb=2048 "${saved[@]}" >"$build/regressions-$t.log" 2>&1; then
      echo "fuzz $t: a saved regression input fails again:"; tail -40 "$build/regressions-$t.log"
      status=1; continue
    fi
  fi
  # 2. Fuzzing: new inputs go to a scratch corpus, the checked-in one is only read.
  work="$build/corpus/$t"; art="$build/artifacts/$t/"
  mkdir -p "$work" "$art"
  dict=()
  [ -f "$root/tests/fuzz/$t.dict" ] && dict=(-dict="$root/tests/fuzz/$t.dict")
  log="$build/fuzz-$t.log"
  if "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
        -print_final_stats=1 -artifact_prefix="$art" "${dict[@]}" \
        "$work" "$root/tests/fuzz/corpus/$t" >"$log" 2>&1; then
    result="ok"
  else
    if grep -q "Test unit written" "$log"; then
      result="FAILED: crash input in $art (log $log)"
    else
      result="FAILED: libFuzzer stopped (log $log)"
    fi
    status=1
    tail -60 "$log"
  fi
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  units=$(find "$work" -type f | wc -l)
  summary+=("$(printf '%-17s %9s executions in %4s s, %2s regressions replayed, %4s corpus units: %s' \
              "$t" "${execs:-?}" "$secs" "${#saved[@]}" "$units" "$result")")
done
echo "== fuzz summary"
printf '%s\n' "${summary[@]}" | tee "$build/fuzz-summary.txt"
exit $status
