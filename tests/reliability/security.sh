#!/usr/bin/env bash
# Security checks on a running service (tests/reliability/security.py).
# Usage: tests/reliability/security.sh BUILD_DIR [--short]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="${1:?usage: tests/reliability/security.sh BUILD_DIR [--short]}"
shift
exec python3 "$here/security.py" "$build/spreadsense" "$@"
