#!/usr/bin/env python3
"""Accuracy against cost for a fidelity-ladder campaign (experiments/accuracy/README.md).

Reads the store directly (read-only) and, for every setting of the ladder (one knob moved from
the common base), reports its cost (CPU time, wall time and particle-steps, means of its runs)
and the deviation of each metric from the finest setting of the same knob, in units of the
replicate spread: |mean_setting - mean_finest| / sd, sd being the spread of single runs at a
fixed setting, pooled over every setting of the ladder (each point's own run and its
replicates; 3 runs per setting give too few degrees of freedom on their own, the pool has 2 per
setting). A deviation <= 2 means the setting stays within twice the noise of the finest one.

usage: analyze.py DB [CAMPAIGN_NAME] [--json OUT.json] [--markdown OUT.md]
"""
import json
import math
import sqlite3
import sys

METRICS = ["H_mean_um", "phi_mean", "RA_attack_deg", "RA_HL_deg"]
# Which way is finer for each knob (the reference scene's direction).
FINER = {"dt_fraction": "lower", "material.E_Pa": "higher", "width_um": "higher",
         "supply_length_mm": "higher", "spreading_length_mm": "higher",
         "powder.d_min_um": "lower", "powder.d_max_um": "higher", "rest_time_ms": "higher",
         "settle_time_ms": "higher", "rest_ke_threshold_J": "lower"}


def mean(v):
    return sum(v) / len(v) if v else float("nan")


def sd(v):
    if len(v) < 2:
        return float("nan")
    m = mean(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def pooled_sd(groups):
    """Pooled standard deviation of repeated values: groups are (sd, n) pairs, those with n >= 2
    count. Returns (sd, degrees of freedom); sd is NaN without any."""
    groups = [(s, n) for s, n in groups if n >= 2]
    dof = sum(n - 1 for _, n in groups)
    ss = sum(s ** 2 * (n - 1) for s, n in groups)
    return (math.sqrt(ss / dof) if dof else float("nan"), dof)


def done_values(point, metric, kinds=None):
    """The metric's values over the point's finished runs (of the given replicate kinds)."""
    v = [r["metrics"].get(metric) for r in point["runs"]
         if r["status"] == "done" and (kinds is None or r["kind"] in kinds)]
    return [x for x in v if x is not None]


def get_path(scene, path):
    o = scene
    for k in path.split("."):
        o = o[k]
    return o


def load(db_path, name=None):
    con = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True)
    q = "SELECT id, name, spec_json FROM campaigns"
    rows = con.execute(q + (" WHERE name = ? ORDER BY id DESC" if name else " ORDER BY id DESC"),
                       (name,) if name else ()).fetchall()
    if not rows:
        sys.exit(f"analyze.py: no campaign{' named ' + name if name else ''} in {db_path}")
    cid, cname, spec = rows[0]
    spec = json.loads(spec)
    points = {}
    for point, kind, index, factors, h, status, scene in con.execute(
            "SELECT l.point_index, l.replicate_kind, l.replicate_index, l.factors_json, l.run_hash,"
            " r.status, r.scene_json FROM campaign_runs l JOIN runs r ON r.hash = l.run_hash"
            " WHERE l.campaign_id = ?", (cid,)):
        p = points.setdefault(point, {"factors": json.loads(factors), "runs": [],
                                      "scene": json.loads(scene)})
        run = {"kind": kind, "index": index, "hash": h, "status": status, "metrics": {}}
        for key, value in con.execute("SELECT key, value FROM metrics WHERE run_hash = ?", (h,)):
            run["metrics"][key] = value
        for key, text in con.execute("SELECT key, json_text FROM series WHERE run_hash = ? AND"
                                     " key IN ('timings', 'D43_profile')", (h,)):
            run[key] = json.loads(text)
        p["runs"].append(run)
    return cid, cname, spec, points


def analyse(spec, points):
    factors = [f["param"] + ("@" + f["contact"] if f.get("contact") else "") for f in spec["factors"]]
    base = points[0]
    # Which knob each point moves: the one whose value differs from the base scene's.
    settings = []
    for k in sorted(points):
        p = points[k]
        done = [r for r in p["runs"] if r["status"] == "done"]
        moved = None
        for f in spec["factors"]:
            if get_path(p["scene"], f["param"]) != get_path(base["scene"], f["param"]):
                moved = f["param"]
        value = get_path(p["scene"], moved) if moved else None
        s = {"point": k, "knob": moved or "base", "value": value, "runs": len(p["runs"]),
             "done": len(done), "failed": [r["status"] for r in p["runs"] if r["status"] != "done"]}
        for key in ("cpu_time_s", "wall_time_s", "particle_steps"):
            s[key] = mean([r["timings"][key] for r in done if key in r.get("timings", {})])
        for m in METRICS + ["max_overlap_ratio"]:
            v = [r["metrics"][m] for r in done if r["metrics"].get(m) is not None]
            s[m] = {"mean": mean(v), "sd": sd(v), "n": len(v)}
        # D43 profile: per bin position, the replicate mean and sd of d43_rel.
        prof = {}
        for r in done:
            for b in r.get("D43_profile") or []:
                if b.get("d43_rel") is not None:
                    prof.setdefault(round(b["x_mm"], 6), []).append(b["d43_rel"])
        s["D43"] = {x: (mean(v), sd(v), len(v)) for x, v in prof.items()}
        settings.append(s)
    by_knob = {}
    for s in settings:
        by_knob.setdefault(s["knob"], []).append(s)
    base_s = by_knob["base"][0]

    # Pooled single-run spread per metric over every replicated setting.
    pooled = {m: pooled_sd((sd(g), len(g)) for g in (done_values(p, m) for p in points.values()))
              for m in METRICS}

    # The D43 profile's single-run spread of d43_rel, pooled over every bin of every setting.
    d43_sd, d43_dof = pooled_sd((v_sd, n) for st in settings for _, v_sd, n in st["D43"].values())

    def deviation(a, b, m):
        spread = pooled[m][0]
        if a["n"] < 1 or b["n"] < 1 or not spread == spread:
            return float("nan")  # not run, or no spread known: not judged
        d = abs(a["mean"] - b["mean"])
        return d / spread if spread > 0 else (0.0 if d == 0 else float("inf"))

    table = []
    for f in spec["factors"]:
        knob = f["param"]
        ladder = [dict(base_s, knob=knob, value=get_path(base["scene"], knob), is_base=True)]
        ladder += [dict(s, is_base=False) for s in by_knob.get(knob, [])]
        finer_low = FINER.get(knob, "higher") == "lower"
        ladder.sort(key=lambda s: s["value"], reverse=not finer_low)
        finest = ladder[0]
        for s in ladder:
            row = {"knob": knob, "value": s["value"], "base": s["is_base"],
                   "finest": s is finest, "runs": s["done"], "failed": s["failed"],
                   "cpu_time_s": s["cpu_time_s"], "wall_time_s": s["wall_time_s"],
                   "particle_steps": s["particle_steps"],
                   "max_overlap_ratio": s["max_overlap_ratio"]["mean"], "deviation": {}}
            for m in METRICS:
                row["deviation"][m] = 0.0 if s is finest else deviation(s[m], finest[m], m)
            common = sorted(set(s["D43"]) & set(finest["D43"]))
            devs = []
            for x in common:
                (ma, _, _), (mb, _, _) = s["D43"][x], finest["D43"][x]
                if d43_sd > 0:
                    devs.append(abs(ma - mb) / d43_sd)
            row["deviation"]["D43_profile"] = 0.0 if s is finest else (max(devs) if devs else float("nan"))
            judged = [v for v in row["deviation"].values() if v == v]
            row["within_2_spreads"] = (all(v <= 2 for v in judged) if judged and s["done"] and
                                       finest["done"] else None)
            table.append(row)
    noise = {m: {"sd_base": base_s[m]["sd"], "mean_base": base_s[m]["mean"],
                 "sd_pooled": pooled[m][0], "dof_pooled": pooled[m][1]} for m in METRICS}
    # Pooled noise by replicate kind over every setting: each point's own run with its
    # same-state replicate, and with its new generation.
    for m in METRICS:
        for kind in ("same_state", "new_generation"):
            groups = (done_values(p, m, ("none", kind)) for p in points.values())
            noise[m]["sd_" + kind], noise[m]["dof_" + kind] = pooled_sd((sd(g), len(g)) for g in groups)
    noise["D43_profile"] = {"sd_pooled_d43_rel": d43_sd, "dof_pooled": d43_dof}
    return {"factors": factors, "table": table, "noise": noise}


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}g}"


def markdown(result):
    out = ["| knob | value | runs | CPU s / run | particle-steps | " +
           " | ".join(METRICS) + " | D43 | max overlap | within 2 spreads |",
           "| --- " * (9 + len(METRICS)) + "|"]
    for r in result["table"]:
        tag = " (base)" if r["base"] else ""
        tag += " (finest)" if r["finest"] else ""
        fails = f" ({len(r['failed'])} {'/'.join(sorted(set(r['failed'])))})" if r["failed"] else ""
        out.append(f"| `{r['knob']}` | {fmt(r['value'])}{tag} | {r['runs']}{fails} | "
                   f"{fmt(r['cpu_time_s'])} | {fmt(r['particle_steps'])} | " +
                   " | ".join(fmt(r["deviation"][m], 2) for m in METRICS) +
                   f" | {fmt(r['deviation']['D43_profile'], 2)} | {fmt(r['max_overlap_ratio'], 2)} | "
                   f"{ {True: 'yes', False: 'no', None: '-'}[r['within_2_spreads']]} |")
    out.append("")
    out.append("| metric | base mean | base sd (3 runs) | sd pooled (the unit above) | sd, same initial state | sd, new generation |")
    out.append("| --- | --- | --- | --- | --- | --- |")
    for m, n in result["noise"].items():
        if m not in METRICS:
            continue
        out.append(f"| `{m}` | {fmt(n['mean_base'])} | {fmt(n['sd_base'])} | "
                   f"{fmt(n['sd_pooled'])} (dof {n['dof_pooled']}) | "
                   f"{fmt(n['sd_same_state'])} (dof {n['dof_same_state']}) | "
                   f"{fmt(n['sd_new_generation'])} (dof {n['dof_new_generation']}) |")
    d = result["noise"]["D43_profile"]
    out.append(f"| `D43_profile` (d43_rel per bin) | - | - | {fmt(d['sd_pooled_d43_rel'])} (dof {d['dof_pooled']}) | - | - |")
    return "\n".join(out) + "\n"


def main(argv):
    args, opts, i = [], {}, 0
    while i < len(argv):
        if argv[i] in ("--json", "--markdown") and i + 1 < len(argv):
            opts[argv[i]] = argv[i + 1]
            i += 2
        elif argv[i].startswith("-"):
            sys.exit(__doc__)
        else:
            args.append(argv[i])
            i += 1
    if not 1 <= len(args) <= 2:
        sys.exit(__doc__)
    cid, name, spec, points = load(args[0], args[1] if len(args) > 1 else None)
    result = analyse(spec, points)
    result.update({"campaign_id": cid, "campaign": name})
    md = markdown(result)
    if "--json" in opts:
        with open(opts["--json"], "w") as f:
            json.dump(result, f, indent=1, default=lambda o: None)
    if "--markdown" in opts:
        with open(opts["--markdown"], "w") as f:
            f.write(md)
    sys.stdout.write(md)


if __name__ == "__main__":
    main(sys.argv[1:])
