#!/usr/bin/env bash
# The fidelity study (README "Accuracy against time"): the ladder campaign (each knob varied
# from a common base, replicated), then the same small OAT at several fidelity levels, all
# through the orchestrator into one store (cached, resumable: run it again to finish), then the
# accuracy table (analyze.py) and the conclusion comparison (conclusions.py).
#
#   bash experiments/accuracy/run.sh [--small] [--with-quick] [--with-standard] [--build DIR] [--workers N] [--db PATH]
#
# --small: a seconds-long version on a tiny scene, for CI (it checks that the study runs and
#          that its figures are sane, not the figures themselves).
# --with-quick: also the OAT at the spreading-quick level (about half an hour on 2 cores).
# --with-standard: also the OAT at the spreading-standard level, the finest (13 runs of about
#   2.7 CPU-minutes each: about 20 minutes on 2 cores; resumable).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="$root/build"
small=0
with_quick=0
with_standard=0
workers=2
db=""
while [ $# -gt 0 ]; do
  case "$1" in
    --small) small=1 ;;
    --with-quick) with_quick=1 ;;
    --with-standard) with_standard=1 ;;
    --build) build="$2"; shift ;;
    --workers) workers="$2"; shift ;;
    --db) db="$2"; shift ;;
    *) echo "usage: run.sh [--small] [--with-quick] [--with-standard] [--build DIR] [--workers N] [--db PATH]" >&2; exit 2 ;;
  esac
  shift
done
bin="$build/spreadsense"
[ -x "$bin" ] || { echo "run.sh: $bin not built" >&2; exit 1; }
py=python3

if [ "$small" = 1 ]; then
  work="$(mktemp -d /tmp/ss-accuracy-XXXXXX)"
  trap 'rm -rf "$work"' EXIT
  db="${db:-$work/study.db}"
  out="$work"
  # The tiny scene: the smoke preset on a 0.4 mm plate with a short rest.
  "$py" - "$here" "$work" <<'PY'
import json, sys
here, work = sys.argv[1], sys.argv[2]
tiny = {"supply_length_mm": 0.4, "spreading_length_mm": 0.4, "blind_length_mm": 0.1,
        "analysis_length_mm": 0.2, "rest_time_ms": 3.0, "settle_time_ms": 0.5,
        "heap_samples": 3, "heap_small_large_samples": 4}
ladder = json.load(open(f"{here}/fidelity-ladder.json"))
ladder["name"] = "fidelity-ladder-small"
ladder["base"]["overrides"] = dict(tiny, dt_fraction=0.2)
ladder["factors"] = [{"param": "dt_fraction", "levels": [0.3]},
                     {"param": "rest_time_ms", "levels": [4.0]}]
ladder["replicates"] = {"same_initial_state": 2, "new_generation": 1, "every_point": True}
json.dump(ladder, open(f"{work}/ladder.json", "w"), indent=1)
for level, dt in (("coarse", 0.3), ("fine", 0.2)):
    oat = json.load(open(f"{here}/oat-smoke.json"))
    oat["name"] = f"conclusions-oat-small-{level}"
    oat["base"]["overrides"] = dict(tiny, dt_fraction=dt)
    oat["factors"] = oat["factors"][:2]
    oat["replicates"] = {"same_initial_state": 2, "new_generation": 1}
    json.dump(oat, open(f"{work}/oat-{level}.json", "w"), indent=1)
PY
  ladder="$work/ladder.json"
  oats=("coarse=$work/oat-coarse.json" "fine=$work/oat-fine.json")
else
  out="$here/results"
  mkdir -p "$out"
  db="${db:-$out/fidelity.db}"
  ladder="$here/fidelity-ladder.json"
  oats=("smoke=$here/oat-smoke.json" "smoke-fine=$here/oat-smoke-fine.json")
  [ "$with_quick" = 1 ] && oats+=("quick=$here/oat-quick.json")
  [ "$with_standard" = 1 ] && oats+=("standard=$here/oat-standard.json")
fi

echo "== fidelity ladder ($ladder) into $db"
"$bin" campaign run "$ladder" --db "$db" --workers "$workers"
if [ "$small" = 0 ]; then
  # The rest ended by a kinetic-energy threshold instead of a fixed time (its own OAT: a scene
  # needs a threshold in its base for the threshold to be a factor).
  echo "== rest by kinetic-energy threshold ($here/fidelity-rest-ke.json)"
  "$bin" campaign run "$here/fidelity-rest-ke.json" --db "$db" --workers "$workers"
fi
levels=()
for spec in "${oats[@]}"; do
  level="${spec%%=*}"
  file="${spec#*=}"
  echo "== OAT at level $level ($file)"
  "$bin" campaign run "$file" --db "$db" --workers "$workers"
  levels+=("$level=$db:$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["name"])' "$file")")
done

ladder_name="$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["name"])' "$ladder")"
echo "== accuracy against cost"
"$py" "$here/analyze.py" "$db" "$ladder_name" --json "$out/fidelity-ladder.json" \
  --markdown "$out/fidelity-ladder.md"
if [ "$small" = 0 ]; then
  "$py" "$here/analyze.py" "$db" fidelity-rest-ke --json "$out/fidelity-rest-ke.json" \
    --markdown "$out/fidelity-rest-ke.md"
fi
echo "== do the conclusions survive?"
"$py" "$here/conclusions.py" "$bin" "${levels[@]}" --json "$out/conclusions.json" \
  --markdown "$out/conclusions.md"

if [ "$small" = 1 ]; then
  # Sanity of the figures: every run done and costed; the coarser step costs fewer
  # particle-steps than the base; deviations are finite numbers or judged not at all.
  "$py" - "$out/fidelity-ladder.json" "$out/conclusions.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))["table"]
c = json.load(open(sys.argv[2]))
rows = {(r["knob"], r["value"]): r for r in t}
assert all(r["runs"] == 3 and r["cpu_time_s"] > 0 and r["particle_steps"] > 0 for r in t), t
base, coarse = rows[("dt_fraction", 0.2)], rows[("dt_fraction", 0.3)]
assert coarse["particle_steps"] < 0.8 * base["particle_steps"], (coarse, base)
assert base["finest"] and not coarse["finest"], (base, coarse)
assert set(c["levels"]) == {"coarse", "fine"} and c["finest"] == "fine", c
assert all(len(v["effects"]) == 2 for m, v in c["levels"]["coarse"].items()
           if isinstance(v, dict) and "effects" in v), c
print("accuracy study (small): ok")
PY
fi
