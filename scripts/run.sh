#!/usr/bin/env bash
# Installs what is needed, builds, and runs the main job: for now a demo of the engine's
# validation scenes (a collision, a JKR pull-off and a rolling test), printing their metrics.
# Usage: bash scripts/run.sh        (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc 2>/dev/null || echo 2)"
out=${SS_DEMO_OUT:-build/demo}
mkdir -p "$out"
for preset in collision pull_off rolling; do
  echo "== $preset"
  build/spreadsense scene --preset "$preset" > "$out/$preset.json"
  build/spreadsense sim "$out/$preset.json" --out "$out/$preset"
done
echo "results under $out/*/result.json"
