#!/usr/bin/env python3
"""Exactness of checkpoint and resume (issue 19) on a scene above the 2 000 particles at which a
run uses a second thread: spreading-quick (about 3 000 particles) at 1 and 2 threads.

For each thread count: an uninterrupted run without checkpoints, then runs of `sim --checkpoint`
stopped by SIGTERM (which writes a checkpoint at the step it stops at and ends the run as
cancelled, exit 4) and started again with the same folder until they complete:
  rest, spreading           one stop at a random step of that phase
  twice                     two stops in one run: in the blade's sweep, then in the settle
  kill-in-write             SIGKILLs at random moments while the run writes a checkpoint at
                            nearly every pause point (--checkpoint-every-steps 1 in the blade's
                            sweep, where every step is one), until 3 landed inside a write: a
                            temporary NAME.tmp.PID file left in the folder shows one; each restart
                            resumes from the newest complete checkpoint.
Every run must end with the uninterrupted run's status, result.json (timings aside) and
final_state.data, byte for byte. Random steps and delays come from --seed and are printed.

  python3 experiments/checkpoint/exactness.py BUILD/spreadsense [--preset spreading-quick]
      [--threads 1,2] [--seed 1] [--only rest,spreading,twice,kill-in-write] [--work DIR]
      [--overrides '{"blade_speed_mm_s": 100}'] [--reuse]

Results: experiments/checkpoint/results/exactness-<preset>.json and a table on stdout. Runs
use OMP_WAIT_POLICY=passive (OpenMP spinning on a busy 2-core machine is very slow).
"""
import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ENV = dict(os.environ, OMP_WAIT_POLICY="passive")
WATCH_EVERY = 1000  # steps between checkpoints while a run is watched for its stop
PREFIX, SUFFIX = "checkpoint-step-", ".ssckpt"


def checkpoints(ck):
    """(steps of the complete checkpoints in ck, sorted; names of temporary files)."""
    try:
        names = os.listdir(ck)
    except OSError:
        return [], []
    steps = sorted(int(n[len(PREFIX):-len(SUFFIX)]) for n in names
                   if n.startswith(PREFIX) and n.endswith(SUFFIX))
    return steps, sorted(n for n in names if SUFFIX + ".tmp." in n)


def load(path):
    with open(path) as f:
        return json.load(f)


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


class Runs:
    """The runs of one scene at one thread count, in `work`."""

    def __init__(self, binary, scene, threads, work):
        self.binary, self.scene, self.threads, self.work = binary, scene, threads, work
        os.makedirs(work, exist_ok=True)

    def command(self, out, ck=None, every=None):
        cmd = [self.binary, "sim", self.scene, "--out", out, "--quiet", "--threads", str(self.threads)]
        if ck:
            cmd += ["--checkpoint", ck, "--checkpoint-every-steps", str(every)]
        return cmd

    def straight(self, reuse=False):
        out = os.path.join(self.work, "straight")
        t0 = time.time()
        reused = reuse and os.path.isfile(os.path.join(out, "result.json"))
        if not reused:
            subprocess.run(self.command(out), check=True, stdout=subprocess.DEVNULL, env=ENV)
        self.reference = out
        self.result = load(os.path.join(out, "result.json"))
        t = self.result["timings"]
        dt, m = t["dt_s"], self.result["metrics"]
        scene = load(self.scene)
        # Phase bounds from the run's own figures: rest until rest_end_time_ms, settle for
        # settle_time_ms at the end.
        self.total = t["steps"]
        self.rest_end = round(m["rest_end_time_ms"] * 1e-3 / dt)
        self.settle_start = self.total - round(scene["settle_time_ms"] * 1e-3 / dt)
        return None if reused else time.time() - t0

    def phase(self, step):
        if step < self.rest_end:
            return "rest"
        return "settle" if step >= self.settle_start else "spreading"

    def segment(self, out, ck, every, log, stop_at=None, part=None, delay=0.0, sig=signal.SIGTERM):
        """One start of the run. With stop_at: once a checkpoint of at least that step exists,
        the signal, `delay` seconds later or (with `part`) that part of the time the last
        interval between checkpoints took. Returns what happened."""
        with open(log, "ab") as err:
            mark = err.tell()
            p = subprocess.Popen(self.command(out, ck, every), stdout=subprocess.DEVNULL,
                                 stderr=err, env=ENV)
        seen = {"step": None, "temporary": []}
        if stop_at is not None:
            appeared = [(None, time.time())]  # (newest step, when it was first seen)
            while p.poll() is None:
                steps, _ = checkpoints(ck)
                if steps and steps[-1] != appeared[-1][0]:
                    appeared.append((steps[-1], time.time()))
                if steps and steps[-1] >= stop_at:
                    break
                time.sleep(0.005)
            if part is not None:
                delay = part * (appeared[-1][1] - appeared[-2][1])
            t_end = time.time() + delay
            while p.poll() is None and time.time() < t_end:
                time.sleep(0.002)
            if p.poll() is None:
                os.kill(p.pid, sig)
        rc = p.wait()
        steps, temporary = checkpoints(ck)
        with open(log, "rb") as f:
            f.seek(mark)
            said = f.read().decode("utf-8", "replace")
        resumed = None
        for line in said.splitlines():  # "spreadsense: resuming from DIR/NAME (step N)"
            if "resuming from" in line:
                resumed = int(line.rsplit("(step ", 1)[1].rstrip(")"))
        seen.update(rc=rc, resumed=resumed, delay_s=delay, newest=steps[-1] if steps else None, temporary=temporary,
                    skipped=[line for line in said.splitlines() if "skipping" in line])
        return seen

    def same_as_reference(self, out):
        a = load(os.path.join(out, "result.json"))
        b = dict(self.result)
        a.pop("timings", None)
        b.pop("timings", None)
        state = read_bytes(os.path.join(out, "final_state.data"))
        return a == b, bool(state) and state == read_bytes(os.path.join(self.reference, "final_state.data"))

    def stopped_run(self, name, targets, rng):
        """Stopped by SIGTERM once past each target step (a random part of an interval later),
        then completed. Returns the row of the table."""
        out, ck, log = (os.path.join(self.work, name + s) for s in ("", "-ck", ".err"))
        shutil.rmtree(ck, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)
        t0, stops, problems = time.time(), [], []
        for target in targets:
            s = self.segment(out, ck, WATCH_EVERY, log, stop_at=target, part=rng.random())
            if s["rc"] != 4:
                problems.append("a stop after step %d ended with exit %s, not 4 (cancelled)" % (target, s["rc"]))
                break
            stops.append(dict(target=target, delay_s=round(s["delay_s"], 3), step=s["newest"],
                              phase=self.phase(s["newest"]), resumed_from=s["resumed"]))
        last = self.segment(out, ck, WATCH_EVERY, log)
        if last["rc"] != 0:
            problems.append("the last start ended with exit %s" % last["rc"])
        resumed = [st["resumed_from"] for st in stops[1:]] + [last["resumed"]]
        for st, r in zip(stops, resumed):
            if r != st["step"]:
                problems.append("stopped at step %s, the next start resumed from %s" % (st["step"], r))
        return self.row(name, out, t0, problems, stops=stops)

    def row(self, name, out, t0, problems, **extra):
        finished = os.path.isfile(os.path.join(out, "result.json"))
        same_result, same_state = self.same_as_reference(out) if finished else (False, False)
        if not (same_result and same_state):
            problems.append("differs from the uninterrupted run (result %s, final state %s)" % (
                "same" if same_result else "differs", "same" if same_state else "differs"))
        return dict(threads=self.threads, case=name, same_result=same_result, same_state=same_state,
                    ok=not problems, problems=problems, wall_s=round(time.time() - t0, 1), **extra)

    def killed_in_writes(self, rng, inside_wanted=3, most=12):
        """SIGTERM once in the sweep, then SIGKILLs while nearly every pause point writes a
        checkpoint (at least 4, until `inside_wanted` of them landed inside a write or `most`
        were sent), then completion at the watching interval."""
        name = "kill-in-write"
        out, ck, log = (os.path.join(self.work, name + s) for s in ("", "-ck", ".err"))
        shutil.rmtree(ck, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)
        t0, problems, rows = time.time(), [], []
        lo, hi = self.rest_end + 2 * WATCH_EVERY, (self.rest_end + self.settle_start) // 2
        first = self.segment(out, ck, WATCH_EVERY, log, stop_at=rng.randrange(lo, hi), part=rng.random())
        if first["rc"] != 4:
            problems.append("the stop in the sweep ended with exit %s" % first["rc"])
        newest, inside = first["newest"], 0
        while len(rows) < 4 or (inside < inside_wanted and len(rows) < most):
            delay = rng.uniform(0.5, 2.0)
            # Started from the newest checkpoint: the kill comes `delay` s after that start.
            s = self.segment(out, ck, 1, log, stop_at=0, delay=delay, sig=signal.SIGKILL)
            if s["rc"] != -signal.SIGKILL:
                problems.append("a killed start ended with %s" % s["rc"])
            if s["resumed"] != newest:
                problems.append("a start resumed from step %s, the newest complete checkpoint was %s" % (
                    s["resumed"], newest))
            rows.append(dict(delay_s=round(delay, 3), resumed_from=s["resumed"], newest_after=s["newest"],
                             temporary=s["temporary"], phase=self.phase(s["newest"] or 0)))
            newest = s["newest"]
            inside += bool(s["temporary"])
        last = self.segment(out, ck, WATCH_EVERY, log)
        if last["rc"] != 0:
            problems.append("the last start ended with exit %s" % last["rc"])
        if last["resumed"] != newest:
            problems.append("the last start resumed from %s, not the newest %s" % (last["resumed"], newest))
        if inside == 0:
            problems.append("no kill landed inside a checkpoint write (no NAME.tmp.PID left)")
        return self.row(name, out, t0, problems, kills=rows, kills_inside_a_write=inside)


def window(runs, phase, rng):
    """A random step well inside a phase, so that the stop (a little after it) stays there."""
    margin = 2 * WATCH_EVERY
    lo, hi = {"rest": (WATCH_EVERY, runs.rest_end - margin),
              "spreading": (runs.rest_end + margin, runs.settle_start - margin),
              "settle": (runs.settle_start + WATCH_EVERY // 2,
                         (runs.settle_start + runs.total) // 2)}[phase]
    return rng.randrange(lo, max(lo + 1, hi))


def describe(row):
    if row["case"] == "kill-in-write":
        what = "%d kills, %d inside a write: %s" % (
            len(row["kills"]), row["kills_inside_a_write"],
            "; ".join("%.2f s: newest %s%s" % (
                k["delay_s"], k["newest_after"],
                ", step %d being written" % int(k["temporary"][0][len(PREFIX):].split(".")[0])
                if k["temporary"] else "") for k in row["kills"]))
    else:
        what = ", ".join("step %d (%s)" % (s["step"], s["phase"]) for s in row["stops"])
    return "%d  %-14s %-6s %-6s %6.1f s  %s%s" % (
        row["threads"], row["case"], "same" if row["same_result"] else "DIFF",
        "same" if row["same_state"] else "DIFF", row["wall_s"], what,
        "" if row["ok"] else "  FAILED: " + "; ".join(row["problems"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("--preset", default="spreading-quick")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", default="")
    ap.add_argument("--overrides", default="{}", help="top-level scene keys to change (JSON)")
    ap.add_argument("--work", default="/tmp/ss-exactness")
    ap.add_argument("--reuse", action="store_true",
                    help="keep the uninterrupted runs already in --work (same binary and scene)")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    only = set(filter(None, a.only.split(",")))
    os.makedirs(a.work, exist_ok=True)
    scene_path = os.path.join(a.work, a.preset + ".json")
    scene = json.loads(subprocess.run([a.binary, "scene", "--preset", a.preset], check=True,
                                      capture_output=True, text=True).stdout)
    scene.update(json.loads(a.overrides))
    with open(scene_path, "w") as f:
        json.dump(scene, f, indent=1)
    print("exactness of resume on %s (seed %d), runs under %s" % (a.preset, a.seed, a.work))
    print("threads case          result state    wall   stops")
    rows, summary = [], []
    for threads in [int(t) for t in a.threads.split(",")]:
        runs = Runs(a.binary, scene_path, threads, os.path.join(a.work, "t%d" % threads))
        wall = runs.straight(a.reuse)
        t = runs.result["timings"]
        summary.append(dict(threads=threads, steps=runs.total, rest_end=runs.rest_end,
                            settle_start=runs.settle_start, particles=t["particles"],
                            particles_final=t["particles_final"],
                            straight_wall_s=None if wall is None else round(wall, 1),
                            straight_cpu_s=t["cpu_time_s"]))
        print("%d  uninterrupted: %d particles (%d at the end), %d steps (rest until %d, settle from %d), "
              "%s s wall, %.1f s CPU" % (threads, t["particles"], t["particles_final"], runs.total,
                                         runs.rest_end, runs.settle_start,
                                         "(reused)" if wall is None else "%.1f" % wall, t["cpu_time_s"]))
        # One stop in the rest, one in the sweep, and two in one run: in the sweep, then in
        # the settle.
        plans = [("rest", [window(runs, "rest", rng)]), ("spreading", [window(runs, "spreading", rng)]),
                 ("twice", [window(runs, "spreading", rng), window(runs, "settle", rng)])]
        plans[2][1].sort()
        for name, targets in plans:
            if only and name not in only:
                continue
            rows.append(runs.stopped_run(name, targets, rng))
            print(describe(rows[-1]), flush=True)
        if not only or "kill-in-write" in only:
            rows.append(runs.killed_in_writes(rng))
            print(describe(rows[-1]), flush=True)
    if len(summary) == 2:
        a_dir, b_dir = (os.path.join(a.work, "t%d" % s["threads"], "straight") for s in summary)
        differ = read_bytes(os.path.join(a_dir, "final_state.data")) != read_bytes(
            os.path.join(b_dir, "final_state.data"))
        print("final states of the uninterrupted runs at %d and %d threads: %s" % (
            summary[0]["threads"], summary[1]["threads"], "differ" if differ else "identical"))
    out = os.path.join(HERE, "results", "exactness-%s%s.json" % (a.preset, "" if a.overrides == "{}" else "-overrides"))
    # A partial run (--only, --threads) replaces its own rows of the results and keeps the rest.
    for r in rows:
        r["seed"] = a.seed
    kept, kept_summary = [], []
    if (only or a.reuse) and os.path.isfile(out):
        before = load(out)
        done = {(r["threads"], r["case"]) for r in rows}
        kept = [r for r in before["runs"] if (r["threads"], r["case"]) not in done]
        fresh = {v["threads"] for v in summary if v["straight_wall_s"] is not None}
        kept_summary = [u for u in before["uninterrupted"] if u["threads"] not in fresh]
        summary = [v for v in summary if v["threads"] in fresh or
                   v["threads"] not in {u["threads"] for u in kept_summary}]
    with open(out, "w") as f:
        json.dump(dict(preset=a.preset, overrides=json.loads(a.overrides),
                       uninterrupted=sorted(kept_summary + summary, key=lambda u: u["threads"]),
                       runs=sorted(kept + rows, key=lambda r: r["threads"])), f, indent=1)
    failed = [r for r in rows if not r["ok"]]
    print("exactness: %d of %d runs identical to the uninterrupted run%s (%s)" % (
        len(rows) - len(failed), len(rows), "" if not failed else ", FAILED", out))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
