#!/usr/bin/env bash
# Side-by-side benchmark of spreadsense against LAMMPS and LIGGGHTS (issue 3); see README.md.
# Usage: experiments/bench/run.sh [bench.py options, e.g. --steps 3000 --repeats 3 --fresh]
# Installs the peers (Debian packages) if absent, builds spreadsense, pours the bed (cached
# under build/bench/), runs every comparison, prints the table and writes results/latest.json.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
build="${SPREADSENSE_BUILD_DIR:-$repo/build}"

need=()
command -v lmp >/dev/null 2>&1 || need+=(lammps)
command -v liggghts >/dev/null 2>&1 || need+=(liggghts)
if [ "${#need[@]}" -gt 0 ]; then
  echo "== installing ${need[*]} (Debian packages)" >&2
  sudo=()
  [ "$(id -u)" -eq 0 ] || sudo=(sudo)
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${need[@]}"
fi
command -v lmp >/dev/null 2>&1 || { echo "lmp (LAMMPS) not found after install" >&2; exit 1; }
command -v liggghts >/dev/null 2>&1 || { echo "liggghts not found after install" >&2; exit 1; }

bash "$here/build_engine.sh" "$build"
# Time a frozen copy: a rebuild of the shared build folder mid-benchmark must not swap binaries.
mkdir -p "$build/bench"
cp "$build/spreadsense" "$build/bench/spreadsense.frozen"

# Everything heavy runs at lower priority (the machine is shared); peers and ours alike.
exec nice -n 10 python3 "$here/bench.py" --spreadsense "$build/bench/spreadsense.frozen" --work "$build/bench" \
  --json "$here/results/latest.json" "$@"
