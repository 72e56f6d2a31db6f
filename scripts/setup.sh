#!/usr/bin/env bash
# Installs everything spreadsense needs to build and test on Debian 12 (bookworm).
# Idempotent: packages already present are skipped by apt.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
pkgs=(build-essential g++ cmake ninja-build pkg-config git ca-certificates
      libeigen3-dev libsqlite3-dev libcpp-httplib-dev nlohmann-json3-dev
      libnlopt-cxx-dev libnlopt-dev libcli11-dev libgtest-dev libgmock-dev python3
      nodejs chromium
      # tests/fuzz (libFuzzer, sanitizers, OpenMP for clang) and tests/reliability
      clang-14 libclang-rt-14-dev libomp-14-dev wrk sqlite3 iproute2
      # tests/under_load.sh's (and tests/fresh_root.sh --load's) busy loops
      stress-ng
      # tests/slurm/run.sh's test cluster
      munge slurmctld slurmd slurm-client)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# npm comes inside NodeSource's nodejs; Debian's own nodejs needs Debian's npm package.
command -v npm >/dev/null 2>&1 || missing+=(npm)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present"
fi

# The dashboard's Plotly bundle and the browser test's playwright-core, pinned by their
# lockfiles; reinstalled only when a lockfile changes.
root="$(cd "$(dirname "$0")/.." && pwd)"
for dir in web_static tests/browser; do
  stamp="$root/$dir/node_modules/.installed-package-lock.json"
  if ! cmp -s "$root/$dir/package-lock.json" "$stamp"; then
    echo "setup: npm ci in $dir"
    (cd "$root/$dir" && npm ci --no-audit --no-fund --loglevel=error)
    cp "$root/$dir/package-lock.json" "$stamp"
  else
    echo "setup: $dir/node_modules up to date"
  fi
done
