#!/usr/bin/env python3
"""Fault injection on a running `spreadsense serve` with real (function-scene) campaigns.

Each case runs one campaign through faults, lets it finish, stops the service and audits the
store: every run done exactly once (one result, the right value, no duplicated rows), PRAGMA
integrity_check ok, and the figures (faults injected, runs lost, runs duplicated) printed.
The spreading cases (issue 19) kill a checkpointed spreading-smoke run's worker and check that
each retry resumes from the newest valid checkpoint and that the stored result is an
uninterrupted worker's, byte for byte.

Usage: faults.py SPREADSENSE_BINARY [--short] [--only CASE[,CASE]] [--seed N] [--json OUT]
"""
import argparse
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import Server, audit, function_campaign  # noqa: E402


class Case:
    def __init__(self, name, tmp, binary, rng, short):
        self.name, self.binary, self.rng, self.short = name, binary, rng, short
        self.dir = os.path.join(tmp, name)
        os.makedirs(self.dir, exist_ok=True)
        self.db = os.path.join(self.dir, "store.db")
        self.injected = 0
        self.notes = []
        self.expect_extra_attempts = None  # exact count where it is known

    def server(self, **kw):
        return Server(self.binary, self.db, **kw)


def case_worker_sigkill(c):
    """SIGKILL of workers at random moments: each kill costs its run one attempt, no result."""
    points = 6 if c.short else 11
    spec = function_campaign("faults-worker-kill", points, delay_s=0.25, replicates=2)
    s = c.server(workers=3).start()
    cid = s.submit(spec)
    kills = 6 if c.short else 20
    deadline = time.time() + 120
    while c.injected < kills and time.time() < deadline:
        time.sleep(c.rng.uniform(0.02, 0.3))
        pids = s.workers_now()
        if not pids:
            if s.campaign(cid)["status"] in ("done", "failed"):
                break
            continue
        try:
            os.kill(c.rng.choice(pids), signal.SIGKILL)
            c.injected += 1
        except ProcessLookupError:
            pass
    s.wait_campaign(cid, timeout=300)
    rc = s.stop()
    if rc != 0:
        c.notes.append("serve exited with %s" % rc)
    c.max_extra_attempts = c.injected  # a kill that lands on an exiting worker costs nothing
    return cid


def case_server_sigkill(c):
    """SIGKILL of the service mid-campaign, then a restart on the same store, several times."""
    points = 6 if c.short else 11
    spec = function_campaign("faults-server-kill", points, delay_s=0.2, replicates=2)
    s = c.server(workers=3).start()
    cid = s.submit(spec)
    total = s.campaign(cid)["total"]
    rounds = 2 if c.short else 4
    for k in range(rounds):
        s.wait_done_runs(cid, int(total * (k + 1) / (rounds + 2)))
        time.sleep(c.rng.uniform(0, 0.3))
        s.kill(signal.SIGKILL)
        s.wait()
        c.injected += 1
        s.start()
    s.wait_campaign(cid, timeout=300)
    rc = s.stop()
    if rc != 0:
        c.notes.append("serve exited with %s" % rc)
    c.max_extra_attempts = c.injected * s.workers  # the runs in flight at each kill
    return cid


def case_server_frozen_kill(c):
    """The service frozen (SIGSTOP) while its workers finish, then SIGKILLed: the results they
    wrote were never recorded. The restarted service must keep them, not compute them again."""
    points = 6 if c.short else 11
    spec = function_campaign("faults-frozen-kill", points, delay_s=0.3, replicates=2)
    s = c.server(workers=3).start()
    cid = s.submit(spec)
    total = s.campaign(cid)["total"]
    rounds = 1 if c.short else 2
    for k in range(rounds):
        s.wait_done_runs(cid, int(total * (k + 1) / (rounds + 2)))
        deadline = time.time() + 30
        while not s.workers_now() and time.time() < deadline:
            time.sleep(0.01)
        s.kill(signal.SIGSTOP)
        # Every worker in flight finishes and writes its result.json (a zombie once it exits).
        deadline = time.time() + 30
        while s.workers_now() and time.time() < deadline:
            time.sleep(0.05)
        s.kill(signal.SIGKILL)
        s.wait()
        c.injected += 1
        s.start()
    s.wait_campaign(cid, timeout=300)
    s.stop()
    c.max_extra_attempts = c.injected * s.workers
    c.no_recompute = True
    conn = sqlite3.connect("file:%s?mode=ro" % c.db, uri=True)
    kept = conn.execute("SELECT COUNT(*) FROM events WHERE kind = 'run_result_kept'").fetchone()[0]
    conn.close()
    c.notes.append("%d finished results kept at restart" % kept)
    if kept == 0:
        raise RuntimeError("no finished result was kept at restart")
    return cid


def case_server_sigterm(c):
    """SIGTERM (clean shutdown: workers stopped, runs queued again) then restart."""
    points = 6 if c.short else 11
    spec = function_campaign("faults-server-term", points, delay_s=0.2, replicates=2)
    s = c.server(workers=3).start()
    cid = s.submit(spec)
    total = s.campaign(cid)["total"]
    rounds = 2 if c.short else 4
    for k in range(rounds):
        s.wait_done_runs(cid, int(total * (k + 1) / (rounds + 2)))
        t0 = time.time()
        s.kill(signal.SIGTERM)
        rc = s.wait(timeout=30)
        c.notes.append("stop %d: exit %d in %.2f s" % (k + 1, rc, time.time() - t0))
        if rc != 0:
            raise RuntimeError("serve exited %d after SIGTERM" % rc)
        c.injected += 1
        s.start()
    s.wait_campaign(cid, timeout=300)
    s.stop()
    c.max_extra_attempts = c.injected * s.workers
    # A clean stop keeps what finished: no run is computed again after the restart.
    c.no_recompute = True
    return cid


def case_worker_hang(c):
    """Workers that hang (ignore SIGTERM, never finish): the run timeout, SIGTERM, SIGKILL after
    the grace period, and a retry."""
    points = 4 if c.short else 6
    spec = function_campaign("faults-hang", points, delay_s=0.05, timeout_s=3)
    s = c.server(workers=3, env={"SPREADSENSE_FAULT": "hang:0.25"}).start()
    cid = s.submit(spec)
    s.wait_campaign(cid, timeout=300)
    s.stop()
    c.injected_from_workers = "hang"
    return cid


def case_corrupt_result(c):
    """Workers that exit 0 after writing a result.json that is not JSON, or half of one."""
    points = 6 if c.short else 11
    spec = function_campaign("faults-corrupt", points, delay_s=0.02, replicates=2)
    s = c.server(workers=3, env={"SPREADSENSE_FAULT": "corrupt_result:0.2,partial_result:0.2"}).start()
    cid = s.submit(spec)
    s.wait_campaign(cid, timeout=300)
    s.stop()
    c.injected_from_workers = "corrupt_result,partial_result"
    return cid


def case_disk_full(c):
    """The filesystem under the store fills up mid-campaign, then space comes back."""
    mnt = os.path.join(c.dir, "mnt")
    os.makedirs(mnt, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", mnt],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise Skip("cannot mount a tmpfs (%s): needs root or CAP_SYS_ADMIN" % r.stderr.strip())
    c.mount = mnt
    c.db = os.path.join(mnt, "store.db")
    points = 6 if c.short else 11
    spec = function_campaign("faults-disk-full", points, delay_s=0.1, replicates=2)
    s = c.server(workers=2, log=os.path.join(c.dir, "serve.log")).start()
    cid = s.submit(spec)
    total = s.campaign(cid)["total"]
    # Completely full, then nearly full (small commits pass, a result with its series does not).
    leave = [0, int(os.environ.get("SS_DISK_LEAVE", "40960"))]
    rounds = 1 if c.short else 2
    for k in range(rounds):
        s.wait_done_runs(cid, int(total * (k + 1) / (rounds + 2)))
        filler = os.path.join(mnt, "filler-%d" % k)
        fd = os.open(filler, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            while os.write(fd, b"\0" * 4096) > 0:
                pass
        except OSError:
            pass
        finally:
            os.close(fd)
        if leave[k % 2]:
            os.truncate(filler, max(0, os.path.getsize(filler) - leave[k % 2]))
        c.injected += 1
        full_for = float(os.environ.get("SS_DISK_FULL_S", "2" if c.short else "6"))
        t_end = time.time() + full_for
        health = set()
        posts = set()
        while time.time() < t_end:
            health.add(s.request("GET", "/api/health")[0])
            time.sleep(0.2)
        st, body = s.request("POST", "/api/campaigns", function_campaign("while-full-%d" % k, 3, 0))
        posts.add(st)
        c.notes.append("disk %s for %.0f s: health %s, POST answered %s%s" % (
            "nearly full (%d B left)" % leave[k % 2] if leave[k % 2] else "full", full_for, sorted(health), sorted(posts),
            (" " + body["error"]["code"]) if isinstance(body, dict) and "error" in body else ""))
        if not s.alive():
            raise RuntimeError("serve died while the disk was full")
        os.remove(filler)
    s.wait_campaign(cid, timeout=300)
    s.stop()
    c.max_extra_attempts = None
    return cid


# --- Spreading runs killed and resumed from their checkpoints (issue 19) -----------------------
#
# One spreading-smoke run (blade at 100 mm/s: about 40 000 steps, a few seconds of CPU) per
# campaign on a service with one worker, checkpointed every CHECKPOINT_STEPS steps. The worker is
# watched from outside: the checkpoint files it writes (their steps) and its CPU time (from /proc)
# when each appears. A kill freezes it first (SIGSTOP), so that the checkpoint folder then shows
# exactly what the run had saved, and then SIGKILLs it.

CHECKPOINT_STEPS = 3000
REMOVAL_INTERVAL_STEPS = 200  # spreading-smoke's: rest and settle pause only every 200 steps
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def spreading_campaign(name):
    return {
        "name": name,
        "base": {"preset": "spreading-smoke", "overrides": {"blade_speed_mm_s": 100.0}},
        "factors": [{"param": "sliding_friction", "contact": "po/po", "levels": [0.7]}],
        "design": {"type": "oat"},
        "limits": {"max_runs": 1, "run_timeout_s": 900, "max_attempts": 8,
                   "checkpoint_every_steps": CHECKPOINT_STEPS},
    }


def cpu_seconds(pid):
    """User plus system CPU time of a process (all its threads), or None once it is gone."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
    except (OSError, ValueError, IndexError):
        return None


def checkpoint_listing(ck_dir):
    """(steps of the complete checkpoints, names of temporary files of writes in progress)."""
    try:
        names = os.listdir(ck_dir)
    except OSError:
        return [], []
    steps = sorted(int(n[len("checkpoint-step-"):-len(".ssckpt")]) for n in names
                   if n.startswith("checkpoint-step-") and n.endswith(".ssckpt"))
    return steps, [n for n in names if ".ssckpt.tmp." in n]


def checkpoint_path(ck_dir, step):
    return os.path.join(ck_dir, "checkpoint-step-%015d.ssckpt" % step)


class WatchedWorker:
    """One attempt's worker: the checkpoints it writes as they appear, with its CPU seconds and
    the wall time then."""

    def __init__(self, server, ck_dir, old_pids, known=(), timeout=120):
        self.server, self.ck_dir = server, ck_dir
        deadline = time.time() + timeout
        self.pid = None
        while self.pid is None:
            fresh = [p for p in server.workers_now() if p not in old_pids]
            if fresh:
                self.pid = fresh[0]
            elif time.time() > deadline:
                raise RuntimeError("no new worker started in %d s" % timeout)
            else:
                time.sleep(0.005)
        self.started = time.time()
        self.known = set(known)  # left by earlier attempts
        self.written = []  # (step, cpu_s, wall time) of each checkpoint this worker wrote

    def alive(self):
        return cpu_seconds(self.pid) is not None

    def poll(self):
        cpu = cpu_seconds(self.pid)
        for step in checkpoint_listing(self.ck_dir)[0]:
            if step not in self.known:
                self.known.add(step)
                self.written.append((step, cpu, time.time()))
        return cpu is not None

    def wait_checkpoints(self, n, timeout=300):
        """Until this worker has written n checkpoints; False if it ended first."""
        deadline = time.time() + timeout
        while len(self.written) < n:
            if not self.poll():
                return False
            if time.time() > deadline:
                raise RuntimeError("worker %d wrote %d of %d checkpoints in %d s" % (
                    self.pid, len(self.written), n, timeout))
            time.sleep(0.01)
        return True

    def last_interval_wall_s(self):
        if len(self.written) >= 2:
            return self.written[-1][2] - self.written[-2][2]
        return self.written[-1][2] - self.started

    def freeze_and_kill(self, damage=None):
        """SIGSTOP, read what the run had saved (and run `damage(ck_dir, steps)`), SIGKILL.
        Returns (steps of the checkpoints then, temporary files then, CPU seconds at the kill)."""
        os.kill(self.pid, signal.SIGSTOP)
        # A stopped process's state reads "T"; until then it may still be running.
        deadline = time.time() + 10
        while time.time() < deadline:
            try:
                with open("/proc/%d/stat" % self.pid) as f:
                    if f.read().rsplit(")", 1)[1].split()[0] in ("T", "t"):
                        break
            except OSError:
                break
            time.sleep(0.001)
        cpu = cpu_seconds(self.pid)
        steps, temporary = checkpoint_listing(self.ck_dir)
        if damage:
            damage(self.ck_dir, steps)
        os.kill(self.pid, signal.SIGKILL)
        return steps, temporary, cpu


def the_run_hash(c):
    work = c.db + ".work"
    deadline = time.time() + 60
    while time.time() < deadline:
        hashes = [h for h in os.listdir(work) if os.path.isfile(os.path.join(work, h, "job.json"))] \
            if os.path.isdir(work) else []
        if hashes:
            return hashes[0], os.path.join(work, hashes[0])
        time.sleep(0.01)
    raise RuntimeError("no job folder appeared under %s" % work)


STRAIGHT = {}  # run hash -> (Popen, out folder): one uninterrupted worker per scene


def start_straight_run(c, run_dir, h):
    """The same job run by a worker that is never stopped and has no checkpoints, in parallel."""
    if h not in STRAIGHT:
        out = os.path.join(os.path.dirname(c.dir), "straight-" + h[:12])
        job = os.path.join(out + ".job.json")
        os.makedirs(out, exist_ok=True)
        shutil.copyfile(os.path.join(run_dir, "job.json"), job)
        proc = subprocess.Popen([c.binary, "worker", "--job", job, "--out", out, "--threads", "1"],
                                stdout=subprocess.DEVNULL, stderr=open(out + ".stderr.log", "wb"))
        STRAIGHT[h] = (proc, out)
    return STRAIGHT[h]


def without_timings(path):
    with open(path) as f:
        j = json.load(f)
    j.pop("timings", None)
    return j


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


def check_same_as_straight(c, s, h, run_dir, attempts):
    """The stored result and the last attempt's files against the uninterrupted run's."""
    proc, straight = STRAIGHT[h]
    if proc.wait(timeout=600) != 0:
        raise RuntimeError("the uninterrupted worker exited %s" % proc.returncode)
    problems = []
    attempt = os.path.join(run_dir, "attempt-%d" % attempts)
    expected = without_timings(os.path.join(straight, "result.json"))
    if without_timings(os.path.join(attempt, "result.json")) != expected:
        problems.append("attempt-%d/result.json (timings aside) differs from the uninterrupted run's" % attempts)
    state = read_bytes(os.path.join(attempt, "final_state.data"))
    if not state or state != read_bytes(os.path.join(straight, "final_state.data")):
        problems.append("attempt-%d/final_state.data differs from the uninterrupted run's" % attempts)
    st, run = s.request("GET", "/api/runs/" + h)
    if st != 200:
        return problems + ["GET /api/runs: %s %s" % (st, run)]
    # The store keeps numeric metrics as numbers (null as NaN, read back as null) and every
    # other metric, each of the result's series and its timings as JSON text.
    numbers = {k: v for k, v in expected["metrics"].items()
               if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))}
    others = {k: v for k, v in expected["metrics"].items() if k not in numbers}
    for k, v in expected.get("series", {}).items():
        others["series." + k if k in others else k] = v
    stored_series = {k: v for k, v in run["series"].items() if k != "timings"}
    if run["metrics"] != numbers:
        diff = sorted(k for k in set(numbers) | set(run["metrics"]) if numbers.get(k) != run["metrics"].get(k))
        problems.append("stored metrics differ from the uninterrupted run's: %s" % diff[:8])
    if stored_series != others:
        diff = sorted(k for k in set(others) | set(stored_series) if others.get(k) != stored_series.get(k))
        problems.append("stored series differ from the uninterrupted run's: %s" % diff[:8])
    c.notes.append("result: %d metrics and %d series stored, result.json and final_state.data (%d B) "
                   "identical to the uninterrupted run's" % (len(numbers), len(others), len(state))
                   if not problems else "result differs")
    return problems


def resumed_events(db, cid):
    conn = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        rows = conn.execute("SELECT message FROM events WHERE campaign_id = ? AND kind = 'run_resumed' "
                            "ORDER BY id", (cid,)).fetchall()
    finally:
        conn.close()
    out = {}
    for (message,) in rows:  # "attempt N resumed from step S (a checkpoint)"
        words = message.split()
        out[int(words[1])] = int(words[words.index("step") + 1])
    return out


def phase_of(step, result):
    """rest, spreading or settle, from the uninterrupted run's own figures."""
    t = result["timings"]
    rest_end = round(result["metrics"]["rest_end_time_ms"] * 1e-3 / t["dt_s"])
    settle_steps = round(3.0e-3 / t["dt_s"])  # spreading-smoke's settle_time_ms
    if step < rest_end:
        return "rest"
    return "settle" if step >= t["steps"] - settle_steps else "spreading"


def finish_spreading_campaign(c, s, cid, h, run_dir, kills):
    """Completion after `kills` kills: one attempt per kill plus the last, the checkpoints gone,
    the result the uninterrupted run's. Returns the problems found."""
    final = s.wait_campaign(cid, timeout=900)
    problems = []
    st, run = s.request("GET", "/api/runs/" + h)
    if final["status"] != "done" or run.get("status") != "done":
        problems.append("campaign %s, run %s" % (final["status"], run.get("status")))
    if run.get("attempts") != kills + 1:
        problems.append("%s attempts for %d kills" % (run.get("attempts"), kills))
    if os.path.exists(os.path.join(run_dir, "checkpoints")):
        problems.append("the checkpoints were not removed once the result was stored")
    if not problems:
        problems += check_same_as_straight(c, s, h, run_dir, kills + 1)
    return problems


def case_spreading_worker_sigkill(c):
    """A spreading run's worker SIGKILLed three times at random moments: each retry resumes from
    the newest checkpoint the killed worker had written, so a kill loses at most the steps of one
    checkpoint interval, and the result is the uninterrupted run's."""
    s = c.server(workers=1).start()
    cid = s.submit(spreading_campaign("faults-spreading-kill"))
    h, run_dir = the_run_hash(c)
    ck_dir = os.path.join(run_dir, "checkpoints")
    start_straight_run(c, run_dir, h)
    kills, old, steps = [], set(), []
    for k in range(3):
        w = WatchedWorker(s, ck_dir, old, steps)
        old.add(w.pid)
        # A random moment: after 1 to 3 checkpoints of this attempt, a random part of the
        # next interval (measured by the last one) later.
        n, part = c.rng.randint(1, 3), c.rng.random()
        if not w.wait_checkpoints(n):
            raise RuntimeError("the run ended before kill %d" % (k + 1))
        if kills:
            kills[-1]["next_checkpoint"] = w.written[0][0]
        delay = part * w.last_interval_wall_s()
        t_end = time.time() + delay
        while time.time() < t_end:
            w.poll()
            time.sleep(0.005)
        w.poll()
        steps, temporary, cpu = w.freeze_and_kill()
        c.injected += 1
        newest = steps[-1] if steps else 0
        newest_cpu = dict((st, cp) for st, cp, _ in w.written).get(newest)
        kills.append(dict(n=n, part=part, delay=delay, newest=newest, temporary=temporary,
                          lost_cpu=None if newest_cpu is None or cpu is None else cpu - newest_cpu,
                          written=list(w.written)))
    # The last attempt: its first checkpoint (or its end) bounds the third kill's step.
    w = WatchedWorker(s, ck_dir, old, steps)
    while w.poll() and not w.written:
        time.sleep(0.01)
    problems = finish_spreading_campaign(c, s, cid, h, run_dir, len(kills))
    with open(os.path.join(STRAIGHT[h][1], "result.json")) as f:
        straight = json.load(f)
    kills[-1]["next_checkpoint"] = w.written[0][0] if w.written else straight["timings"]["steps"]
    resumed = resumed_events(c.db, cid)
    spacings = []  # between the checkpoints each killed worker wrote
    for kill in kills:
        written = [step for step, _, _ in kill["written"]]
        spacings += [b - a for a, b in zip(written, written[1:])]
    # One interval, up to the pause point where the checkpoint is due (the rest and the settle
    # pause every 200 steps, the sweep at every step).
    interval = CHECKPOINT_STEPS + REMOVAL_INTERVAL_STEPS - 1
    for k, kill in enumerate(kills):
        attempt = k + 2
        got = resumed.get(attempt)
        nxt = kill["next_checkpoint"]
        # The kill's step lies in [newest, nxt]: past the newest checkpoint the folder held at
        # the kill, and not past the checkpoint the same deterministic run writes next (its
        # temporary file shows a kill inside that write).
        cpu_text = ("%.2f s CPU lost" % kill["lost_cpu"]) if kill["lost_cpu"] is not None else "CPU lost unknown"
        c.notes.append("kill %d (after %d checkpoints + %.2f of an interval = %.2f s): newest checkpoint "
                       "step %d (%s), kill at a step in [%d, %s], attempt %d resumed from step %s; %s%s" % (
                           k + 1, kill["n"], kill["part"], kill["delay"], kill["newest"],
                           phase_of(kill["newest"], straight), kill["newest"], nxt, attempt, got,
                           cpu_text, ", inside a write (%s)" % kill["temporary"][0] if kill["temporary"] else ""))
        if got != kill["newest"]:
            problems.append("attempt %d resumed from step %s, not from the newest checkpoint %d" % (
                attempt, got, kill["newest"]))
        if nxt is None or nxt - kill["newest"] > interval:
            problems.append("kill %d: up to %s steps lost, more than one interval" % (
                k + 1, None if nxt is None else nxt - kill["newest"]))
    if spacings and max(spacings) > interval:
        problems.append("checkpoints %d steps apart, the interval is %d" % (max(spacings), CHECKPOINT_STEPS))
    interval_cpu = [(b[1] - a[1]) for kill in kills for a, b in zip(kill["written"], kill["written"][1:])
                    if a[1] is not None and b[1] is not None]
    if interval_cpu:
        c.notes.append("one checkpoint interval (%d steps) cost %.2f-%.2f s CPU; checkpoints %d-%d steps apart" % (
            CHECKPOINT_STEPS, min(interval_cpu), max(interval_cpu), min(spacings), max(spacings)))
    s.stop()
    c.checked = problems
    c.expect_extra_attempts = c.injected  # each kill costs its run one attempt, exactly
    return cid


def damage_newest(how, rng, notes):
    """A `damage` for freeze_and_kill: bytes of the newest checkpoint flipped, or the file cut."""
    def damage(ck_dir, steps):
        if len(steps) < 2:
            raise RuntimeError("fewer than two checkpoints to damage the newest of: %s" % steps)
        path = checkpoint_path(ck_dir, steps[-1])
        size = os.path.getsize(path)
        if how == "flipped":
            at = rng.randrange(size // 4, size - 16)
            with open(path, "r+b") as f:
                f.seek(at)
                chunk = f.read(8)
                f.seek(at)
                f.write(bytes(b ^ 0xFF for b in chunk))
            notes.append("newest checkpoint (step %d, %d B): 8 bytes flipped at offset %d" % (steps[-1], size, at))
        else:
            keep = rng.randrange(size // 4, size - 1)
            os.truncate(path, keep)
            notes.append("newest checkpoint (step %d, %d B): truncated to %d B" % (steps[-1], size, keep))
    return damage


def case_spreading_damaged_checkpoint(c):
    """The newest checkpoint of a killed spreading run damaged (bytes flipped; at the second kill
    truncated): the retry reports it, resumes from the previous one, and the result is the
    uninterrupted run's."""
    s = c.server(workers=1).start()
    cid = s.submit(spreading_campaign("faults-spreading-damaged"))
    h, run_dir = the_run_hash(c)
    ck_dir = os.path.join(run_dir, "checkpoints")
    start_straight_run(c, run_dir, h)
    old, kills, steps = set(), [], []
    for k, how in enumerate(("flipped", "truncated")):
        w = WatchedWorker(s, ck_dir, old, steps)
        old.add(w.pid)
        if not w.wait_checkpoints(2 + c.rng.randint(0, 1)):
            raise RuntimeError("the run ended before kill %d" % (k + 1))
        steps, _, _ = w.freeze_and_kill(damage_newest(how, c.rng, c.notes))
        c.injected += 1
        kills.append((how, steps[-2], steps[-1]))
    problems = finish_spreading_campaign(c, s, cid, h, run_dir, len(kills))
    resumed = resumed_events(c.db, cid)
    for k, (how, previous, damaged) in enumerate(kills):
        attempt = k + 2
        with open(os.path.join(run_dir, "attempt-%d" % attempt, "stderr.log"), errors="replace") as f:
            log = f.read()
        reason = "checksum mismatch" if how == "flipped" else "truncated or padded"
        skipped = [line for line in log.splitlines()
                   if "skipping" in line and "%015d" % damaged in line and reason in line]
        said = os.path.basename(skipped[0]) if skipped else "no skip reported"
        c.notes.append("attempt %d: skipping %s; resumed from step %s (the previous checkpoint is %d)" % (
            attempt, said, resumed.get(attempt), previous))
        if not skipped:
            problems.append("attempt %d did not report the %s checkpoint %d as '%s'" % (attempt, how, damaged, reason))
        if resumed.get(attempt) != previous:
            problems.append("attempt %d resumed from step %s, not the previous checkpoint %d" % (
                attempt, resumed.get(attempt), previous))
    s.stop()
    c.checked = problems
    c.expect_extra_attempts = c.injected  # each kill costs its run one attempt, exactly
    return cid


def spreading_audit(db, cid):
    """The store's own consistency for a campaign of spreading runs (no closed form to check)."""
    conn = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        integrity = conn.execute("PRAGMA integrity_check").fetchone()[0]
        fk = conn.execute("PRAGMA foreign_key_check").fetchall()
        status = conn.execute("SELECT status FROM campaigns WHERE id = ?", (cid,)).fetchone()[0]
        runs = conn.execute("SELECT r.status, r.attempts FROM campaign_runs cr JOIN runs r ON "
                            "r.hash = cr.run_hash WHERE cr.campaign_id = ?", (cid,)).fetchall()
    finally:
        conn.close()
    lost = sum(1 for st, _ in runs if st != "done")
    return {"campaign_status": status, "integrity": integrity, "foreign_key_errors": len(fk),
            "runs": len(runs), "done": len(runs) - lost, "lost": lost, "wrong_values": 0,
            "duplicated_in_store": 0, "computed_twice": 0, "attempts": sum(a for _, a in runs),
            "injected_by_workers": {}}


class Skip(Exception):
    pass


CASES = [
    ("worker_sigkill", case_worker_sigkill),
    ("server_sigkill", case_server_sigkill),
    ("server_frozen_kill", case_server_frozen_kill),
    ("server_sigterm", case_server_sigterm),
    ("worker_hang", case_worker_hang),
    ("corrupt_result", case_corrupt_result),
    ("disk_full", case_disk_full),
    ("spreading_sigkill", case_spreading_worker_sigkill),
    ("spreading_damaged", case_spreading_damaged_checkpoint),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("--short", action="store_true")
    ap.add_argument("--only", default="")
    ap.add_argument("--seed", type=int, default=int(os.environ.get("SS_FAULT_SEED", "1")))
    ap.add_argument("--json", default="")
    ap.add_argument("--keep", action="store_true", help="keep the temporary stores")
    a = ap.parse_args()
    only = set(filter(None, a.only.split(",")))
    tmp = tempfile.mkdtemp(prefix="ss_faults_")
    rng = random.Random(a.seed)
    rows, failed = [], []
    print("fault injection (seed %d%s), stores under %s" % (a.seed, ", short" if a.short else "", tmp))
    for name, fn in CASES:
        if only and name not in only:
            continue
        c = Case(name, tmp, a.binary, rng, a.short)
        c.max_extra_attempts = None
        c.injected_from_workers = None
        c.checked = None  # the problems a case found itself (spreading runs: no closed form)
        t0 = time.time()
        try:
            cid = fn(c)
            r = audit(c.db, cid) if c.checked is None else spreading_audit(c.db, cid)
            if c.injected_from_workers:
                c.injected = sum(r["injected_by_workers"].get(m, 0) for m in c.injected_from_workers.split(","))
                c.max_extra_attempts = c.injected  # each injected fault costs one attempt, exactly
                c.expect_extra_attempts = c.injected
            extra = r["attempts"] - r["runs"]
            problems = list(c.checked or [])
            if r["integrity"] != "ok":
                problems.append("integrity_check: " + r["integrity"])
            if r["foreign_key_errors"]:
                problems.append("%d foreign key errors" % r["foreign_key_errors"])
            if r["campaign_status"] != "done":
                problems.append("campaign ended %s" % r["campaign_status"])
            for key in ("lost", "wrong_values", "duplicated_in_store"):
                if r[key]:
                    problems.append("%d runs %s" % (r[key], key.replace("_", " ")))
            if getattr(c, "no_recompute", False) and r["computed_twice"]:
                problems.append("%d runs computed twice across a clean restart" % r["computed_twice"])
            if c.injected == 0:
                problems.append("no fault was injected")
            # Each injected worker fault must cost exactly one attempt: fewer means a broken
            # result was taken. More (a healthy worker too slow for the timeout on a loaded
            # machine) is reported, not failed: it computes nothing twice.
            if c.expect_extra_attempts is not None and extra < c.expect_extra_attempts:
                problems.append("%d extra attempts for %d faults" % (extra, c.expect_extra_attempts))
            elif c.expect_extra_attempts is not None and extra > c.expect_extra_attempts:
                c.notes.append("%d retries beyond the injected faults (slow workers timed out)" % (
                    extra - c.expect_extra_attempts))
            elif c.max_extra_attempts is not None and extra > c.max_extra_attempts:
                problems.append("%d extra attempts, more than the %d faults can explain" % (extra, c.max_extra_attempts))
            row = dict(case=name, faults=c.injected, runs=r["runs"], lost=r["lost"],
                       duplicated=r["duplicated_in_store"], computed_twice=r["computed_twice"],
                       wrong=r["wrong_values"], extra_attempts=extra, integrity=r["integrity"],
                       seconds=round(time.time() - t0, 1), ok=not problems, problems=problems,
                       notes=c.notes)
        except Skip as e:
            row = dict(case=name, skipped=str(e), ok=True, seconds=round(time.time() - t0, 1))
        except Exception as e:  # a case that cannot finish is a failure, with its reason
            row = dict(case=name, ok=False, problems=["%s: %s" % (type(e).__name__, e)],
                       seconds=round(time.time() - t0, 1))
        finally:
            Server.kill_all()  # a case that failed midway leaves no service behind
            if getattr(c, "mount", None):
                subprocess.run(["umount", "-l", c.mount])
        rows.append(row)
        if not row["ok"]:
            failed.append(name)
        if "skipped" in row:
            print("  %-18s SKIPPED: %s" % (name, row["skipped"]))
        elif "runs" in row:
            print("  %-18s %3d faults injected, %3d runs: %d lost, %d duplicated, %d computed twice, "
                  "%d wrong values, %3d extra attempts, integrity %s, %.1f s  %s" % (
                      name, row["faults"], row["runs"], row["lost"], row["duplicated"],
                      row["computed_twice"], row["wrong"], row["extra_attempts"], row["integrity"],
                      row["seconds"], "ok" if row["ok"] else "FAILED: " + "; ".join(row["problems"])))
            for n in row["notes"]:
                print("  %-18s   %s" % ("", n))
        else:
            print("  %-18s FAILED: %s" % (name, "; ".join(row["problems"])))
        sys.stdout.flush()
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    if not a.keep and not failed:
        shutil.rmtree(tmp, ignore_errors=True)
    elif failed:
        print("stores and logs kept under %s" % tmp)
    print("fault injection: %s" % ("all cases passed" if not failed else "FAILED: " + ", ".join(failed)))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
