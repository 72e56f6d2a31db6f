#!/usr/bin/env bash
# Tiny version of the benchmark: proves the pipeline (pour, data file, our runs and, where
# installed, the LAMMPS and LIGGGHTS runs and their parsing) still works. 500 particles,
# 200 steps, one repeat; no timing assertions. Exits non-zero on any failure.
# Usage: experiments/bench/smoke.sh
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${SPREADSENSE_BUILD_DIR:-$repo/build}"
bash "$here/build_engine.sh" "$build"
work="$build/bench-smoke"
mkdir -p "$work"
cp "$build/spreadsense" "$work/spreadsense.frozen"
nice -n 10 python3 "$here/bench.py" --smoke --fresh --spreadsense "$work/spreadsense.frozen" --work "$work" \
  --json "$work/smoke.json"
echo "bench smoke: ok"
