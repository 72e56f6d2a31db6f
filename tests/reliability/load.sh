#!/usr/bin/env bash
# wrk against the read endpoints while a campaign runs (tests/reliability/load.py).
# Usage: tests/reliability/load.sh BUILD_DIR [--rate 500] [--short] [--json OUT]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:?usage: tests/reliability/load.sh BUILD_DIR [--rate 500] [--short]}"
shift
command -v wrk >/dev/null 2>&1 || { echo "load: wrk missing; run scripts/setup.sh" >&2; exit 2; }
exec python3 "$here/load.py" "$build/spreadsense" "$@"
