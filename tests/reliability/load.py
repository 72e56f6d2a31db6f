#!/usr/bin/env python3
"""Load on the read endpoints while a campaign runs, with wrk.

1. Paced load: wrk with C connections, each waiting PACE ms between requests (a wrk Lua
   `delay()`; wrk has no -R), against GET /api/campaigns, /api/campaigns/{id},
   /api/campaigns/{id}/runs and /api/health in turn, while a DEM campaign runs. Reports the
   achieved requests/s and p50/p99 latency per endpoint, and the campaign's wall time against
   the same campaign (other seeds) without load, run before and after it.
2. Saturation: wrk with 32 connections and no pacing, per endpoint, while a campaign runs.

Usage: load.py SPREADSENSE_BINARY [--rate 500] [--short] [--json OUT]
Exit 1 on an error answer; also, except with --short, when a goal is missed.
"""
import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import Server  # noqa: E402

PACED_LUA = """
local path = os.getenv("SS_PATH")
local pace = tonumber(os.getenv("SS_PACE_MS"))
request = function() return wrk.format("GET", path) end
delay = function() return pace end
"""


def dem_campaign(name, seed, runs):
    """A packing OAT: DEM runs of a fraction of a second each (CPU-bound)."""
    levels = [0.3 + 0.6 * i / (runs - 1) for i in range(runs)]
    return {"name": name,
            "base": {"preset": "packing", "overrides": {"seed": seed, "settle_time_s": 0.002}},
            "factors": [{"param": "restitution", "contact": "po/po", "levels": levels}],
            "design": {"type": "oat"},
            "limits": {"run_timeout_s": 300}}


def to_ms(text):
    m = re.match(r"([\d.]+)(us|ms|s|m)$", text)
    if not m:
        return float("nan")
    v, unit = float(m.group(1)), m.group(2)
    return v * {"us": 1e-3, "ms": 1.0, "s": 1e3, "m": 6e4}[unit]


def raise_priority():
    """wrk shares this machine's 2 cores with the campaign's worker and the service: at the
    campaign's start its own cycle stretched to 16 ms (388 requests/s offered instead of 575,
    with the service answering in 0.55 ms at p50). Clients of a real service run elsewhere, so
    wrk runs at nice -5 where it may (root) and the service and the worker compete as usual."""
    try:
        os.nice(-5)
    except OSError:
        pass


def wrk(port, path, seconds, connections, pace_ms=None, lua_dir=None):
    args = ["wrk", "-t", "1" if connections <= 16 else "2", "-c", str(connections),
            "-d", "%ds" % seconds, "--latency", "--timeout", "5s"]
    env = dict(os.environ, SS_PATH=path)
    if pace_ms is not None:
        script = os.path.join(lua_dir, "paced.lua")
        with open(script, "w") as f:
            f.write(PACED_LUA)
        args += ["-s", script]
        env["SS_PACE_MS"] = str(pace_ms)
    args.append("http://127.0.0.1:%d%s" % (port, path))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(args, capture_output=True, text=True, env=env, timeout=seconds + 30,
                         preexec_fn=raise_priority).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = {"path": path, "connections": connections, "pace_ms": pace_ms, "seconds": seconds}
    r["wrk_cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    m = re.search(r"Requests/sec:\s+([\d.]+)", out)
    r["rps"] = float(m.group(1)) if m else float("nan")
    for pct in ("50", "90", "99"):
        m = re.search(r"^\s+%s(?:\.000)?%%\s+(\S+)" % pct, out, re.M)
        r["p%s_ms" % pct] = to_ms(m.group(1)) if m else float("nan")
    m = re.search(r"(\d+) requests in", out)
    r["requests"] = int(m.group(1)) if m else 0
    m = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    r["non_2xx"] = int(m.group(1)) if m else 0
    m = re.search(r"Socket errors: (.*)", out)
    r["socket_errors"] = m.group(1).strip() if m else ""
    return r


def cpu_s(pid):
    """User + system CPU seconds of a process (all its threads, not its children)."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def timed_campaign(s, spec, during=None):
    """The campaign's own duration, from its creation to its last status change (done), as the
    store records them: `during` (wrk) runs for a fixed time, which must not be counted as the
    campaign's when the campaign ends first."""
    cid = s.submit(spec)
    extra = during(cid) if during else None
    c = s.wait_campaign(cid, timeout=900)
    if c["status"] != "done":
        raise RuntimeError("campaign %s ended %s" % (spec["name"], c["status"]))
    return c["updated_at"] - c["created_at"], cid, extra


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--short", action="store_true")
    ap.add_argument("--json", default="")
    a = ap.parse_args()
    if not shutil.which("wrk"):
        print("load: wrk is not installed (apt-get install wrk; scripts/setup.sh does)")
        return 2
    tmp = tempfile.mkdtemp(prefix="ss_load_")
    runs = 4 if a.short else 10
    s = Server(a.binary, os.path.join(tmp, "load.db"), workers=1).start()
    try:
        # A finished campaign gives the per-id endpoints something to read.
        t_warm, warm_id, _ = timed_campaign(s, dem_campaign("load-warmup", 100, 3))
        paths = ["/api/campaigns", "/api/campaigns/%d" % warm_id,
                 "/api/campaigns/%d/runs" % warm_id, "/api/health"]
        connections = 16
        # Each connection sends a request, waits for its answer, then `pace` ms. The answer
        # and wrk's own timer take part of each cycle (3 to 6 ms here: with a 1 ms allowance
        # the offered rate came out at 380-480 requests/s instead of 500), so a 3 s trial on
        # /api/health measures that overhead and the pause is set to leave room for it.
        # The windows' rates still scatter by about +-20 % around the aim (wrk's timers on a
        # machine the campaign keeps busy), so the aim is 15 % above the goal's rate: a window
        # offered more than the goal asks is a harder test, one offered less proves nothing.
        aim = 1.15 * a.rate

        def pause_for(overhead):
            return max(1, int(round(1000.0 * connections / aim - overhead)))

        overhead_ms = 3.0
        pace_ms = pause_for(overhead_ms)
        trial = wrk(s.port, "/api/health", 3, connections, pace_ms, tmp)
        if trial["rps"] > 0:
            overhead_ms = 1000.0 * connections / trial["rps"] - pace_ms
            pace_ms = pause_for(overhead_ms)

        # Unloaded and loaded campaigns alternate (other seeds, the same cost), so drift in
        # what else this machine runs falls on both.
        base_times, loaded_times, paced_rows = [], [], []
        t, _, _ = timed_campaign(s, dem_campaign("load-baseline-0", 10, runs))
        base_times.append(t)
        for k in range(1 if a.short else 2):
            per = max(2, int(base_times[-1] * 1.25 / len(paths)) + 1)

            def paced(cid):
                rows = []
                nonlocal pace_ms, overhead_ms
                for p in paths:
                    c0 = cpu_s(s.proc.pid)
                    r = wrk(s.port, p, per, connections, pace_ms, tmp)
                    # The cycle's overhead grows under the campaign's load (in one run of three
                    # the offered rate fell to 373-509): the next window's pause follows the
                    # overhead measured so far (halfway: a full correction oscillated).
                    if r["rps"] > 0:
                        overhead_ms = 0.5 * (overhead_ms + 1000.0 * connections / r["rps"] - pace_ms)
                        pace_ms = pause_for(overhead_ms)
                    # The service's own CPU per request (its HTTP threads and scheduler).
                    r["server_cpu_ms_per_request"] = 1000.0 * (cpu_s(s.proc.pid) - c0) / max(1, r["requests"])
                    rows.append(r)
                return rows

            t, _, rows = timed_campaign(s, dem_campaign("load-under-load-%d" % k, 20 + k, runs), paced)
            loaded_times.append(t)
            paced_rows += rows
            t, _, _ = timed_campaign(s, dem_campaign("load-baseline-%d" % (k + 1), 11 + k, runs))
            base_times.append(t)
        baseline = sum(base_times) / len(base_times)
        loaded = sum(loaded_times) / len(loaded_times)
        slowdown = 100.0 * (loaded - baseline) / baseline

        def saturate(cid):
            return [wrk(s.port, p, 3 if a.short else 5, 32) for p in paths]

        _, _, sat_rows = timed_campaign(s, dem_campaign("load-saturation", 4, runs), saturate)
    finally:
        s.stop()
    print("load: %d connections, each pausing after each answer (goal %.0f requests/s, aim %.0f), "
          "while a %d-run packing campaign runs on 1 worker" % (connections, a.rate, aim, runs))
    print("  %-28s %6s %9s %9s %9s %9s %8s %14s %11s" % ("endpoint", "pause", "req/s", "p50 ms", "p90 ms",
                                                        "p99 ms", "errors", "server CPU ms", "wrk CPU ms"))
    for r in paced_rows:
        print("  %-28s %6d %9.1f %9.2f %9.2f %9.2f %8d %14.3f %11.3f" % (
            r["path"], r["pace_ms"], r["rps"], r["p50_ms"], r["p90_ms"], r["p99_ms"], r["non_2xx"],
            r["server_cpu_ms_per_request"], 1000.0 * r["wrk_cpu_s"] / max(1, r["requests"])))
    print("  campaign wall time: under load %s s (mean %.1f), without %s s (mean %.1f): slowdown %+.1f %%" % (
        ", ".join("%.1f" % t for t in loaded_times), loaded,
        ", ".join("%.1f" % t for t in base_times), baseline, slowdown))
    print("  load average during the run: %s" % open("/proc/loadavg").read().split()[:3])
    print("saturation: 32 connections, no pacing, while a campaign runs")
    for r in sat_rows:
        print("  %-28s %9.1f %9.2f %9.2f %9.2f %8d %s" % (r["path"], r["rps"], r["p50_ms"], r["p90_ms"],
                                                        r["p99_ms"], r["non_2xx"], r["socket_errors"]))
    ok = all(r["non_2xx"] == 0 and r["requests"] > 0 for r in paced_rows + sat_rows)
    p99_ok = all(r["p99_ms"] < 20 for r in paced_rows)
    rate_ok = all(r["rps"] >= 0.9 * a.rate for r in paced_rows)
    print("goals: p99 < 20 ms at %.0f req/s: %s (achieved %s req/s); slowdown <= 10 %%: %s" % (
        a.rate, "met" if p99_ok and rate_ok else "NOT met",
        "/".join("%.0f" % r["rps"] for r in paced_rows), "met" if slowdown <= 10 else "NOT met"))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"paced": paced_rows, "saturation": sat_rows, "slowdown_pct": slowdown,
                       "loaded_s": loaded_times, "baseline_s": base_times}, f, indent=1)
    shutil.rmtree(tmp, ignore_errors=True)
    # Errors fail every run. The goals fail the full run, the check that the goal is met; the
    # short run (CI, on a machine shared with other jobs) reports them only.
    goals_ok = p99_ok and rate_ok and slowdown <= 10
    if not ok:
        return 1
    return 0 if goals_ok or a.short else 1


if __name__ == "__main__":
    sys.exit(main())
