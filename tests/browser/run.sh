#!/usr/bin/env bash
# The dashboard in a real browser (CTest `browser_dashboard`): Debian's chromium, headless,
# driven by playwright-core against `spreadsense serve --demo`. Screenshots: build/screenshots/.
# Usage: tests/browser/run.sh SPREADSENSE_BINARY [SCREENSHOT_DIR]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
binary="${1:?usage: run.sh SPREADSENSE_BINARY [SCREENSHOT_DIR]}"
shots="${2:-$root/build/screenshots}"
for need in /usr/bin/chromium "$here/node_modules/playwright-core" \
            "$root/web_static/node_modules/plotly.js-dist-min/plotly.min.js"; do
  if [ ! -e "$need" ]; then
    echo "browser test: $need is missing; run scripts/setup.sh" >&2
    exit 1
  fi
done
exec node "$here/dashboard.mjs" "$binary" "$root" "$shots"
