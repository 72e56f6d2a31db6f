#!/usr/bin/env python3
"""Does the conclusion of a sensitivity study survive at reduced fidelity?

Given the same small OAT campaign run at several fidelity levels, compares each level with the
finest one, per metric: the ranking of the factors by effect size, the sign of each effect
(mean at the factor's highest level minus mean at its lowest), and whether each effect exceeds
the noise (OAT rule: effect > 2 x the reference replicates' sd). A level agrees with the finest
when the factors that stand out of the noise at the finest level also do at this level, in the
same order and with the same signs; Spearman's rho over all factors is reported beside it.

usage: conclusions.py BINARY LEVEL=DB:CAMPAIGN_NAME ... [--finest LEVEL] [--json OUT] [--markdown OUT]
(the last LEVEL is the finest unless --finest says otherwise)
"""
import json
import sqlite3
import subprocess
import sys


def report(binary, db, name):
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    row = con.execute("SELECT id FROM campaigns WHERE name = ? ORDER BY id DESC", (name,)).fetchone()
    if not row:
        sys.exit(f"conclusions.py: no campaign {name!r} in {db}")
    out = subprocess.run([binary, "campaign", "report", "--db", db, str(row[0]), "--json"],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def ranks(values):
    order = sorted(range(len(values)), key=lambda i: values[i])
    r = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return r


def spearman(a, b):
    ra, rb = ranks(a), ranks(b)
    n = len(a)
    ma, mb = sum(ra) / n, sum(rb) / n
    num = sum((x - ma) * (y - mb) for x, y in zip(ra, rb))
    den = (sum((x - ma) ** 2 for x in ra) * sum((y - mb) ** 2 for y in rb)) ** 0.5
    return num / den if den else float("nan")


def effects(rep, metric):
    out = {}
    for factor, e in rep.get("oat", {}).get(metric, {}).items():
        mean = e["mean"]
        out[factor] = {"effect": e["effect"], "signed": mean[-1] - mean[0],
                       "above_noise": e["within_noise"] is False, "noise_std": e["noise_std"]}
    return out


def reference(rep, metric):
    """The reference point's mean, replicate sd and run count (the OAT point shared by every
    factor: the one with the most runs)."""
    for e in rep.get("oat", {}).get(metric, {}).values():
        k = max(range(len(e["n"])), key=lambda i: e["n"][i])
        return {"mean": e["mean"][k], "std": e["std"][k], "runs": e["n"][k]}
    return None


def compare(level, fine):
    factors = sorted(fine)
    if set(level) != set(fine):
        return {"agrees": False, "why": "different factors"}
    rho = spearman([level[f]["effect"] for f in factors], [fine[f]["effect"] for f in factors])
    strong = sorted((f for f in factors if fine[f]["above_noise"]), key=lambda f: -fine[f]["effect"])
    strong_here = sorted((f for f in factors if level[f]["above_noise"]), key=lambda f: -level[f]["effect"])
    signs = all((level[f]["signed"] > 0) == (fine[f]["signed"] > 0) for f in strong)
    same_order = [f for f in strong_here if f in strong] == strong and set(strong_here) == set(strong)
    why = []
    if not same_order:
        why.append(f"above noise: {' > '.join(strong_here) or 'none'} here, "
                   f"{' > '.join(strong) or 'none'} at the finest")
    if not signs:
        why.append("a sign differs")
    return {"rho": rho, "signs_agree": signs, "order_agrees": same_order,
            "agrees": same_order and signs, "why": "; ".join(why)}


def main(argv):
    opts, levels, i = {}, [], 0
    while i < len(argv):
        if argv[i] in ("--finest", "--json", "--markdown") and i + 1 < len(argv):
            opts[argv[i]] = argv[i + 1]
            i += 2
        else:
            levels.append(argv[i])
            i += 1
    if len(levels) < 3 or "=" not in "".join(levels[1:]):
        sys.exit(__doc__)
    binary = levels.pop(0)
    runs = {}
    for spec in levels:
        name, _, rest = spec.partition("=")
        db, _, campaign = rest.rpartition(":")
        runs[name] = report(binary, db, campaign)
    finest = opts.get("--finest", list(runs)[-1])
    metrics = sorted(runs[finest].get("oat", {}))
    result = {"finest": finest, "levels": {}}
    md = ["| level | metric | ranking (effect, sign; * = above noise) | rho vs finest | agrees |",
          "| --- | --- | --- | --- | --- |"]
    for name, rep in runs.items():
        result["levels"][name] = {}
        for m in metrics:
            e, fine = effects(rep, m), effects(runs[finest], m)
            c = compare(e, fine) if name != finest else {"rho": 1.0, "agrees": True, "why": ""}
            result["levels"][name][m] = {"effects": e, "comparison": c}
            ranking = ", ".join(
                f"{f} {'+' if v['signed'] > 0 else '-'}{v['effect']:.3g}{'*' if v['above_noise'] else ''}"
                for f, v in sorted(e.items(), key=lambda kv: -kv[1]["effect"]))
            verdict = "finest" if name == finest else ("yes" if c["agrees"] else "no: " + c["why"])
            md.append(f"| {name} | `{m}` | {ranking} | {c.get('rho', float('nan')):.2f} | {verdict} |")
        result["levels"][name]["agrees_on_every_metric"] = all(
            result["levels"][name][m]["comparison"]["agrees"] for m in metrics)
    # The numerical noise at each level, by replicate kind (the report's noise section).
    md += ["", "| level | metric | sd, same initial state (runs) | sd, new generation (runs) | ratio |",
           "| --- | --- | --- | --- | --- |"]
    for name, rep in runs.items():
        for m in metrics:
            n = rep.get("noise", {}).get(m)
            if not n:
                continue
            result["levels"][name].setdefault("noise", {})[m] = n
            f = lambda v: "-" if v is None else f"{v:.3g}"
            md.append(f"| {name} | `{m}` | {f(n['same_initial_state']['std'])} ({n['same_initial_state']['runs']}) | "
                      f"{f(n['new_generation']['std'])} ({n['new_generation']['runs']}) | "
                      f"{f(n.get('generation_to_state_ratio'))} |")
    # The reference parameters at each level against the finest: how far a level's own metrics
    # are from the finest's, in units of the finest level's replicate sd (the preset rule:
    # within 2). This is the knobs' combined effect, where the ladder moves each alone.
    md += ["", "| level | metric | reference mean (sd, runs) | finest's mean (sd) | deviation in finest sd | within 2 |",
           "| --- | --- | --- | --- | --- | --- |"]
    for name, rep in runs.items():
        if name == finest:
            continue
        for m in metrics:
            r, f = reference(rep, m), reference(runs[finest], m)
            if not r or not f or not f["std"]:
                continue
            dev = abs(r["mean"] - f["mean"]) / f["std"]
            result["levels"][name].setdefault("reference_deviation", {})[m] = {
                "mean": r["mean"], "std": r["std"], "runs": r["runs"], "finest_mean": f["mean"],
                "finest_std": f["std"], "deviation": dev, "within_2": dev <= 2}
            md.append(f"| {name} | `{m}` | {r['mean']:.4g} ({r['std']:.3g}, {r['runs']}) | "
                      f"{f['mean']:.4g} ({f['std']:.3g}) | {dev:.2f} | {'yes' if dev <= 2 else '**no**'} |")
    # What each report left out (a point without a value: an unstable or failed run).
    notes = [(name, n) for name, rep in runs.items() for n in rep.get("notes", [])]
    if notes:
        md += ["", "Left out by the reports:"] + [f"- {name}: {n}" for name, n in notes]
        for name, n in notes:
            result["levels"][name].setdefault("notes", []).append(n)
    text = "\n".join(md) + "\n"
    if "--json" in opts:
        with open(opts["--json"], "w") as f:
            json.dump(result, f, indent=1)
    if "--markdown" in opts:
        with open(opts["--markdown"], "w") as f:
            f.write(text)
    sys.stdout.write(text)


if __name__ == "__main__":
    main(sys.argv[1:])
