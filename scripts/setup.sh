#!/usr/bin/env bash
# Installs everything spreadsense needs to build and test on Debian 12 (bookworm).
# Idempotent: packages already present are skipped by apt.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
pkgs=(build-essential g++ cmake ninja-build pkg-config git ca-certificates
      libeigen3-dev libsqlite3-dev libcpp-httplib-dev nlohmann-json3-dev
      libnlopt-cxx-dev libnlopt-dev libgtest-dev libgmock-dev python3)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present"
fi
