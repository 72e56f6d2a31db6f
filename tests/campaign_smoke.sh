#!/usr/bin/env bash
# The reference study's OAT design (its 8 factors at their low and high ends, 3 + 2 reference
# replicates) at smoke fidelity, end to end through `campaign run` on
# local workers: it must finish `done` and report OAT effects for every factor.
# Usage: tests/campaign_smoke.sh path/to/spreadsense
set -euo pipefail
bin="$1"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin" campaign run "$here/../experiments/campaigns/reference-oat-smoke.json" --db "$work/c.db" \
  --workers 2 --json > "$work/run.json"
python3 - "$work/run.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
assert s["status"] == "done", s
assert s["done"] + s.get("unstable", 0) == s["total"] and s["failed"] == 0, s
print("campaign:", s)
PY
id=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["id"])' "$work/run.json")
"$bin" campaign report --db "$work/c.db" "$id" --json > "$work/report.json"
python3 - "$work/report.json" "$here/../experiments/campaigns/reference-oat-smoke.json" <<'PY'
import json, sys
r, spec = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
oat = r["oat"]
for metric in spec["metrics"]:
    assert metric in oat, (metric, list(oat))
    for f in spec["factors"]:
        name = f["param"] + "@" + f["contact"]
        assert name in oat[metric], (metric, name, list(oat[metric]))
noise = r["noise"]
for metric in spec["metrics"]:
    n = noise[metric]
    # 3 same-state runs and 3 new-generation runs (the reference's own run in both).
    assert n["same_initial_state"]["runs"] + n["new_generation"]["runs"] >= 4, n
    assert n["all"]["std"] is None or n["all"]["std"] >= 0, n
print("report: oat effects for", len(spec["factors"]), "factors x", len(spec["metrics"]), "metrics")
PY
echo "campaign smoke: ok"
