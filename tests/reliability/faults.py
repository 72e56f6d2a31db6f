#!/usr/bin/env python3
"""Fault injection on a running `spreadsense serve` with real (function-scene) campaigns.

Each case runs one campaign through faults, lets it finish, stops the service and audits the
store: every run done exactly once (one result, the right value, no duplicated rows), PRAGMA
integrity_check ok, and the figures (faults injected, runs lost, runs duplicated) printed.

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
        t0 = time.time()
        try:
            cid = fn(c)
            r = audit(c.db, cid)
            if c.injected_from_workers:
                c.injected = sum(r["injected_by_workers"].get(m, 0) for m in c.injected_from_workers.split(","))
                c.max_extra_attempts = c.injected  # each injected fault costs one attempt, exactly
                c.expect_extra_attempts = c.injected
            extra = r["attempts"] - r["runs"]
            problems = []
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
