#!/usr/bin/env bash
# Installs what is needed, builds, and starts the service with the demo campaigns; the first
# line it prints is the dashboard's URL. Ctrl-C stops it (running runs resume at the next start).
# Usage: bash scripts/run.sh [serve options, e.g. --port 9000 --workers 4]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc 2>/dev/null || echo 2)" --target spreadsense
exec build/spreadsense serve --db build/demo.db --demo "$@"
