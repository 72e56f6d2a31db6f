#!/usr/bin/env bash
# Bitwise before/after check (issue 17): builds the base commit's spreadsense (default: the one
# in tests/bitwise/BASE, the last commit before the restructure) and this tree's, runs the cases
# of check.py with both and compares. The base's build and outputs are cached under
# build/bitwise/base-<sha>/, so repeated checks only run the new binary.
# Usage: tests/bitwise/run.sh [--base REF] [check.py options, e.g. --only spreading-smoke]
# Environment: SS_BUILD_DIR (this tree's build folder, default build/), SS_BITWISE_BASE_DIR.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
ref="$(tr -d '[:space:]' < "$here/BASE")"
if [ "${1:-}" = "--base" ]; then ref="$2"; shift 2; fi
sha="$(git -C "$repo" rev-parse --verify "$ref^{commit}")"
work="$repo/build/bitwise"
# SS_BITWISE_BASE_DIR: where the base build and its outputs live (share it between checkouts).
base="${SS_BITWISE_BASE_DIR:-$work}/base-$sha"
if [ ! -x "$base/build/spreadsense" ]; then
  echo "== building the base $sha"
  rm -rf "$base/src"
  mkdir -p "$base/src"
  git -C "$repo" archive "$sha" | tar -x -C "$base/src"
  cmake -S "$base/src" -B "$base/build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSS_BUILD_TESTS=OFF >/dev/null
  cmake --build "$base/build" -j"$(nproc)" --target spreadsense >/dev/null
fi
echo "== building this tree"
build="${SS_BUILD_DIR:-$repo/build}"
cmake -S "$repo" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)" --target spreadsense >/dev/null
mkdir -p "$work"
cp "$build/spreadsense" "$work/spreadsense.new"
exec python3 "$here/check.py" --base-bin "$base/build/spreadsense" --new-bin "$work/spreadsense.new" \
  --base-cache "$base/out" --work "$work" "$@"
