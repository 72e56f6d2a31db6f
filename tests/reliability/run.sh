#!/usr/bin/env bash
# Fault injection on a running service (tests/reliability/faults.py): worker SIGKILLs, service
# SIGKILL and SIGTERM with restarts, hanging workers, corrupt and partial results, a full disk.
# Usage: tests/reliability/run.sh BUILD_DIR [--short] [faults.py options]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:?usage: tests/reliability/run.sh BUILD_DIR [--short]}"
shift
bin="$build/spreadsense"
[ -x "$bin" ] || { echo "reliability: no spreadsense binary at $bin" >&2; exit 2; }
exec python3 "$here/faults.py" "$bin" "$@"
