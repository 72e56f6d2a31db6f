"""Shared by the reliability suite: start `spreadsense serve` on a temporary store, talk to its
API over loopback, find its worker processes, and audit the store after a campaign.

Standard library only; every process is started here with an argument list (no shell) and
signalled by its own pid.
"""
import http.client
import json
import math
import os
import signal
import sqlite3
import subprocess
import time


class Server:
    """One `spreadsense serve` process; restartable on the same store."""

    started = []  # every Server, so a failing case can still stop its service

    @classmethod
    def kill_all(cls):
        for s in cls.started:
            if s.alive():
                s.proc.kill()
                s.proc.wait()
        cls.started = []

    def __init__(self, binary, db, workers=2, env=None, extra=(), log=None):
        Server.started.append(self)
        self.binary, self.db, self.workers = binary, db, workers
        self.log = log or db + ".serve.log"
        self.env = dict(os.environ, **(env or {}))
        self.extra = list(extra)
        self.proc = None
        self.port = None
        self.starts = 0

    def start(self, timeout=30):
        log = open(self.log, "ab")
        args = [self.binary, "serve", "--db", self.db, "--port", "0", "--bind", "127.0.0.1",
                "--workers", str(self.workers)] + self.extra
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=log, env=self.env)
        log.close()
        deadline = time.time() + timeout
        line = self.proc.stdout.readline().decode()
        if "http://" not in line or time.time() > deadline:
            raise RuntimeError("serve did not start: %r (log %s)" % (line, self.log))
        self.port = int(line.rsplit(":", 1)[1].strip().strip("/"))
        self.starts += 1
        return self

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def kill(self, sig):
        os.kill(self.proc.pid, sig)

    def wait(self, timeout=30):
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
            raise RuntimeError("serve did not exit within %d s of its signal" % timeout)
        finally:
            self.proc.stdout.close()
        return rc

    def stop(self):
        if self.alive():
            self.kill(signal.SIGTERM)
            return self.wait()
        return self.proc.returncode if self.proc else None

    def request(self, method, path, body=None, headers=None, timeout=10):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            data = None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
            h = {"Content-Type": "application/json"} if data is not None else {}
            h.update(headers or {})
            conn.request(method, path, body=data, headers=h)
            r = conn.getresponse()
            text = r.read().decode("utf-8", "replace")
            try:
                return r.status, json.loads(text)
            except ValueError:
                return r.status, text
        finally:
            conn.close()

    def submit(self, spec):
        status, body = self.request("POST", "/api/campaigns", spec)
        if status not in (200, 201):
            raise RuntimeError("campaign refused: %s %s" % (status, body))
        return body["id"]

    def campaign(self, cid):
        status, body = self.request("GET", "/api/campaigns/%d" % cid)
        if status != 200:
            raise RuntimeError("GET campaign %d: %s %s" % (cid, status, body))
        return body

    def wait_campaign(self, cid, timeout=300, until=("done", "failed", "cancelled")):
        deadline = time.time() + timeout
        while time.time() < deadline:
            c = self.campaign(cid)
            if c["status"] in until:
                return c
            time.sleep(0.1)
        raise RuntimeError("campaign %d not finished in %d s: %s" % (cid, timeout, self.campaign(cid)))

    def wait_done_runs(self, cid, n, timeout=120):
        deadline = time.time() + timeout
        while time.time() < deadline:
            c = self.campaign(cid)
            if c["done"] >= n or c["status"] in ("done", "failed", "cancelled"):
                return c
            time.sleep(0.05)
        raise RuntimeError("campaign %d: fewer than %d runs done in %d s" % (cid, n, timeout))

    def workers_now(self):
        """Pids of this server's `spreadsense worker` children (read from /proc)."""
        pids = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                with open("/proc/%s/stat" % entry) as f:
                    stat = f.read()
                ppid = int(stat[stat.rindex(")") + 2:].split()[1])
                if ppid != self.proc.pid:
                    continue
                with open("/proc/%s/cmdline" % entry, "rb") as f:
                    argv = f.read().split(b"\0")
                if len(argv) > 1 and argv[1] == b"worker" and stat[stat.rindex(")") + 2] != "Z":
                    pids.append(int(entry))
            except (OSError, ValueError, IndexError):
                continue
        return pids


def function_campaign(name, points, delay_s, replicates=1, timeout_s=60, attempts=20, noise=0.0):
    """An OAT on the Ishigami function: 1 + 3 (points - 1) design points times `replicates`."""
    levels = [-3.0 + 6.0 * i / (points - 1) for i in range(points)]
    return {
        "name": name,
        "base": {"preset": "function", "overrides": {"delay_s": delay_s, "noise_std": noise}},
        "factors": [{"param": p, "levels": levels} for p in ("x1", "x2", "x3")],
        "design": {"type": "oat"},
        "replicates": {"same_initial_state": replicates},
        "metrics": ["y"],
        "limits": {"max_runs": 5000, "run_timeout_s": timeout_s, "max_attempts": attempts},
    }


def ishigami(x1, x2, x3, a=7.0, b=0.1):
    return math.sin(x1) + a * math.sin(x2) ** 2 + b * x3 ** 4 * math.sin(x1)


def audit(db, cid):
    """What the store says about campaign `cid`, checked against independent facts: each run's
    y against the Ishigami closed form, each result file in the work folder."""
    conn = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        integrity = conn.execute("PRAGMA integrity_check").fetchone()[0]
        fk = conn.execute("PRAGMA foreign_key_check").fetchall()
        links = conn.execute(
            "SELECT cr.point_index, cr.replicate_kind, cr.replicate_index, r.hash, r.status, "
            "r.attempts, r.scene_json FROM campaign_runs cr JOIN runs r ON r.hash = cr.run_hash "
            "WHERE cr.campaign_id = ?", (cid,)).fetchall()
        metric_rows = dict(conn.execute(
            "SELECT m.run_hash, COUNT(*) FROM metrics m WHERE m.run_hash IN "
            "(SELECT run_hash FROM campaign_runs WHERE campaign_id = ?) GROUP BY m.run_hash",
            (cid,)).fetchall())
        y = dict(conn.execute(
            "SELECT run_hash, value FROM metrics WHERE key = 'y' AND run_hash IN "
            "(SELECT run_hash FROM campaign_runs WHERE campaign_id = ?)", (cid,)).fetchall())
        status = conn.execute("SELECT status FROM campaigns WHERE id = ?", (cid,)).fetchone()[0]
    finally:
        conn.close()
    runs = {}
    for point, kind, rep, h, st, attempts, scene in links:
        runs[h] = (st, attempts, json.loads(scene))
    lost = [h for h, (st, _, _) in runs.items() if st != "done"]
    wrong = []
    for h, (st, _, scene) in runs.items():
        if st != "done":
            continue
        expected = ishigami(scene["x1"], scene["x2"], scene["x3"], scene.get("a", 7.0), scene.get("b", 0.1))
        if scene.get("noise_std", 0) == 0 and (h not in y or abs(y[h] - expected) > 1e-9 * max(1, abs(expected))):
            wrong.append(h)
    dup_metrics = [h for h, n in metric_rows.items() if n != 1]
    # Independent of the store: attempts whose worker wrote a complete "ok" result.
    work = db + ".work"
    computed = {}
    for h in runs:
        n = 0
        d = os.path.join(work, h)
        for a in (os.listdir(d) if os.path.isdir(d) else []):
            try:
                with open(os.path.join(d, a, "result.json")) as f:
                    if json.load(f).get("status") == "ok":
                        n += 1
            except (OSError, ValueError):
                pass
        computed[h] = n
    injected = {}
    for h in runs:
        d = os.path.join(work, h)
        for a in (os.listdir(d) if os.path.isdir(d) else []):
            try:
                with open(os.path.join(d, a, "stderr.log"), errors="replace") as f:
                    text = f.read()
            except OSError:
                continue
            for mode in ("hang", "corrupt_result", "partial_result"):
                if "injecting " + mode in text:
                    injected[mode] = injected.get(mode, 0) + 1
    return {
        "campaign_status": status,
        "integrity": integrity,
        "foreign_key_errors": len(fk),
        "runs": len(runs),
        "links": len(links),
        "done": len(runs) - len(lost),
        "lost": len(lost),
        "wrong_values": len(wrong),
        "duplicated_in_store": len(dup_metrics),
        "computed_twice": sum(1 for n in computed.values() if n > 1),
        "attempts": sum(a for _, a, _ in runs.values()),
        "injected_by_workers": injected,
    }
