#!/usr/bin/env bash
# Builds build/spreadsense (Release) if the build folder is not configured yet, else an
# incremental build of the one target. Usage: build_engine.sh BUILD_DIR
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="$1"
if [ "${SPREADSENSE_NO_BUILD:-0}" = 1 ]; then
  [ -x "$build/spreadsense" ] || { echo "SPREADSENSE_NO_BUILD=1 but $build/spreadsense is missing" >&2; exit 1; }
  exit 0
fi
if [ ! -f "$build/CMakeCache.txt" ]; then
  echo "== configuring $build" >&2
  nice -n 10 cmake -S "$repo" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >&2
fi
echo "== building spreadsense" >&2
nice -n 10 cmake --build "$build" --target spreadsense -j2 >&2
