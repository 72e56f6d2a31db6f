#!/usr/bin/env bash
# Installs what is needed, builds (warnings as errors) and runs every test suite, then the
# engine tests again under AddressSanitizer + UndefinedBehaviorSanitizer.
# Usage: bash scripts/test.sh        (from the repository root; CI runs exactly this)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs=$(nproc 2>/dev/null || echo 2)

echo "== build (Release, -Werror)"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DSS_WERROR=ON
cmake --build build -j"$jobs"

echo "== tests"
ctest --test-dir build --output-on-failure -j"$jobs" --timeout 1200

if [ "${SS_SKIP_SANITIZE:-0}" != 1 ]; then
  echo "== engine tests under ASan + UBSan"
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSS_WERROR=ON \
        -DSS_SANITIZE=ON -DSS_ENGINE_ONLY=ON
  cmake --build build-asan -j"$jobs" --target engine_tests
  # The slowest physics sweeps are covered by the Release run; under the sanitizers the
  # point is memory and UB errors on every code path, which the short cases reach.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs" --timeout 1800
fi
echo "== all tests passed"
