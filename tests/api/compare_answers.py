#!/usr/bin/env python3
"""Answers of two `spreadsense serve` binaries to the same requests, compared: every route with
every method, bad ids, query parameters and bodies in combination (which refusal comes first),
OPTIONS/HEAD, the OpenAPI document, and the data endpoints of a finished function campaign and
calibration. Used to show that a change of the API's code leaves what it answers unchanged
(statuses, headers, bodies; times dropped).

Usage: compare_answers.py [--new-route PATH]... BASE_BINARY NEW_BINARY [STATIC_DIR]
--new-route PATH: a route the new binary adds (e.g. /api/designs): its answers are listed but may
differ, and the OpenAPI documents are compared without that path.
Exit 0 when every answer is the same; otherwise prints the differences and exits 1.
"""
import argparse
import http.client
import json
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
STATIC = os.path.join(HERE, "..", "..", "web_static")

# Keys whose values are clocks: left out of the comparison.
TIMES = {"uptime_s", "created_at", "updated_at", "ts", "started_at", "ended_at", "wall_time_s",
         "mean_run_wall_s", "eta_s", "timings", "elapsed_s"}
J = {"Content-Type": "application/json"}

FUNCTION_OAT = {
    "name": "compare", "base": {"preset": "function"},
    "factors": [{"param": "x1", "levels": [-1.0, 0.0, 1.0]},
                {"param": "x2", "levels": [-1.0, 0.0, 1.0]}],
    "design": {"type": "oat"}, "replicates": {"same_initial_state": 2},
    "limits": {"max_runs": 100, "run_timeout_s": 60}}


def linear_scene(c):
    s = {"kind": "function", "name": "linear", "coefficients": c, "noise_std": 0.0, "seed": 1,
         "replicate": 0}
    for i in range(len(c)):
        s["x%d" % (i + 1)] = 0.0
    return s


LINEAR_CALIBRATION = {
    "name": "compare-cal",
    "free": [{"param": "x1", "bounds": [0.0, 1.0], "start": 0.8},
             {"param": "x2", "bounds": [0.0, 1.0], "start": 0.2}],
    "targets": [{"name": "A", "metric": "y", "value": 1.7, "sigma": 0.02,
                 "scene": linear_scene([1, 2])},
                {"name": "B", "metric": "y", "value": 0.2, "sigma": 0.02,
                 "scene": linear_scene([3, -1])}],
    "method": {"type": "direct", "algorithm": "bobyqa", "max_evaluations": 30},
    "analysis": {"replicates": 1}}


def drop_times(v):
    if isinstance(v, dict):
        return {k: drop_times(x) for k, x in v.items() if k not in TIMES}
    if isinstance(v, list):
        return [drop_times(x) for x in v]
    if isinstance(v, str):  # process ids in event messages
        return re.sub(r"\b(pid|worker) [0-9]+", r"\1 N", v)
    return v


class Service:
    def __init__(self, binary, static_dir, work):
        db = os.path.join(work, "store.db")
        self.proc = subprocess.Popen(
            [binary, "serve", "--db", db, "--port", "0", "--workers", "1", "--static", static_dir],
            stdout=subprocess.PIPE, stderr=open(os.path.join(work, "log"), "w"))
        line = self.proc.stdout.readline().decode()
        self.port = int(line.strip().rstrip("/").rsplit(":", 1)[1])

    def request(self, method, target, body=None, headers=None):
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        c.putrequest(method, target, skip_accept_encoding=True)
        data = body.encode() if isinstance(body, str) else body
        for k, v in (headers or {}).items():
            c.putheader(k, v)
        if data is not None:
            c.putheader("Content-Length", str(len(data)))
        c.endheaders(data)
        r = c.getresponse()
        text = r.read()
        c.close()
        return r.status, dict((k.lower(), v) for k, v in r.getheaders()), text

    def json(self, target):
        return json.loads(self.request("GET", target)[2])

    def wait(self, target, until=("done", "failed", "cancelled"), timeout=300):
        end = time.time() + timeout
        while time.time() < end:
            j = self.json(target)
            if j.get("status") in until:
                return j
            time.sleep(0.2)
        raise RuntimeError("timed out waiting for " + target)

    def stop(self):
        self.proc.terminate()
        self.proc.wait(30)


def probes(hash_):
    """(method, target, body, headers) for every combination worth comparing."""
    out = []
    paths = ["/api/health", "/api/openapi.json", "/api/presets", "/api/campaigns",
             "/api/campaigns/1", "/api/campaigns/1/cancel", "/api/campaigns/1/runs",
             "/api/campaigns/1/sensitivity", "/api/campaigns/1/results.csv",
             "/api/runs/" + hash_, "/api/calibrations", "/api/calibrations/1",
             "/api/calibrations/1/cancel", "/api/campaigns/2", "/api/campaigns/2/runs",
             "/api/campaigns/2/sensitivity", "/api/campaigns/2/results.csv", "/api/designs"]
    for p in paths:
        for m in ["GET", "HEAD", "OPTIONS", "PUT", "DELETE", "PATCH"]:
            out.append((m, p, None, {}))
        out.append(("POST", p, "", {}))
        out.append(("POST", p, "{}", J))
        out.append(("GET", p + "?x=1", None, {}))
    bad_ids = ["0", "abc", "00", "-3", "1e0", "%20", "99999999999999999999999", "424242"]
    for i in bad_ids:
        for tail in ["", "/cancel", "/runs", "/sensitivity", "/results.csv", "/delete"]:
            for kind in ["campaigns", "calibrations"]:
                t = "/api/%s/%s%s" % (kind, i, tail)
                out.append(("GET", t, None, {}))
                out.append(("GET", t + "?x=1", None, {}))
                out.append(("POST", t, None, {}))
                out.append(("POST", t + "?x=1", "{", J))
    for h in ["not-a-hash", "A" * 64, "a" * 64, hash_ + "a", hash_[:63] + "%00"]:
        out.append(("GET", "/api/runs/" + h, None, {}))
        out.append(("GET", "/api/runs/" + h + "?x=1", None, {}))
        out.append(("POST", "/api/runs/" + h, None, {}))
    for p in ["/api", "/api/", "/api//health", "/api/health/", "/api/campaigns/",
              "/api/campaigns/1/", "/api/runs/", "/api/runs/x/y", "/api/campaign",
              "/api/campaigns/1/runs/x", "/", "/index.html", "/app.js", "/nope",
              "/../etc/passwd", "/%2e%2e/x"]:
        out.append(("GET", p, None, {}))
        out.append(("POST", p, "{}", J))
        out.append(("OPTIONS", p, None, {}))
    for s in ["", "y", "y,x1", "H_map_um;rm", ",", "a" * 65, ",".join("k%d" % i for i in range(17)),
              "series_that_is_absent"]:
        out.append(("GET", "/api/campaigns/1/runs?series=" + s, None, {}))
        out.append(("GET", "/api/campaigns/1/runs?series=" + s + "&x=2", None, {}))
        out.append(("GET", "/api/campaigns/424242/runs?series=" + s, None, {}))
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    for p in ["/api/campaigns", "/api/calibrations", "/api/campaigns/1/cancel",
              "/api/calibrations/1/cancel", "/api/campaigns/424242/cancel"]:
        for body, headers in [("{", J), ("[1]", J), ("", J), ("a=1", form), ("{}", {}),
                              ('{"force": true}', J), ("{}", {"Content-Type": "text/plain"}),
                              ("{}", {"Content-Type": "application/json; charset=latin1"})]:
            out.append(("POST", p, body, headers))
            out.append(("POST", p + "?force=1", body, headers))
    out.append(("POST", "/api/campaigns", json.dumps(FUNCTION_OAT), J))  # the same file again
    out.append(("POST", "/api/calibrations", json.dumps(LINEAR_CALIBRATION), J))
    out.append(("GET", "/index.html", None, {"If-None-Match": "\"nope\""}))
    return out


def record(binary, static_dir):
    with tempfile.TemporaryDirectory(prefix="ss-compare-") as work:
        s = Service(binary, static_dir, work)
        try:
            s.request("POST", "/api/campaigns", json.dumps(FUNCTION_OAT), J)
            s.wait("/api/campaigns/1")
            s.request("POST", "/api/calibrations", json.dumps(LINEAR_CALIBRATION), J)
            s.wait("/api/calibrations/1")
            hash_ = s.json("/api/campaigns/1/runs")["runs"][0]["run_hash"]
            answers = [{"openapi_bytes": s.request("GET", "/api/openapi.json")[2].decode()}]
            for method, target, body, headers in probes(hash_):
                status, h, text = s.request(method, target, body, headers)
                h.pop("date", None)
                body_out = text.decode("utf-8", "replace")
                if h.get("content-type", "").startswith("application/json"):
                    h.pop("content-length", None)  # the times dropped change it
                if h.get("content-type", "").startswith("application/json") and text:
                    body_out = drop_times(json.loads(text))
                answers.append({"request": [method, target, body, headers], "status": status,
                                "headers": h, "body": body_out})
            return answers
        finally:
            s.stop()


def without_paths(doc_text, paths):
    doc = json.loads(doc_text)
    for p in paths:
        doc.get("paths", {}).pop(p, None)
    return doc


def without_new_paths(answer, paths):
    """The answer with the new routes left out of an OpenAPI document it carries."""
    body = answer["body"]
    if not (isinstance(body, dict) and "openapi" in body and paths):
        return answer
    out = dict(answer)
    out["body"] = dict(body, paths={k: v for k, v in body["paths"].items() if k not in paths})
    return out


def main():
    parser = argparse.ArgumentParser(usage=__doc__)
    parser.add_argument("--new-route", action="append", default=[])
    parser.add_argument("base_binary")
    parser.add_argument("new_binary")
    parser.add_argument("static_dir", nargs="?", default=STATIC)
    args = parser.parse_args()
    new_routes = set(args.new_route)
    base = record(args.base_binary, args.static_dir)
    new = record(args.new_binary, args.static_dir)
    doc_a, doc_b = base.pop(0)["openapi_bytes"], new.pop(0)["openapi_bytes"]
    doc_differs = without_paths(doc_a, new_routes) != without_paths(doc_b, new_routes)
    if doc_a == doc_b:
        print("/api/openapi.json: byte-identical (%d bytes)" % len(doc_a))
    elif json.loads(doc_a) == json.loads(doc_b):
        print("/api/openapi.json: identical except key order")
    elif not doc_differs:
        added = sorted(set(json.loads(doc_b)["paths"]) - set(json.loads(doc_a)["paths"]))
        print("/api/openapi.json: identical apart from the new paths %s" % ", ".join(added))
    else:
        print("/api/openapi.json: DIFFERS")
    differ = 0
    expected = 0
    for a, b in zip(base, new):
        a, b = without_new_paths(a, new_routes), without_new_paths(b, new_routes)
        if a != b and a["request"][1].split("?")[0] in new_routes:
            expected += 1
            print("new route: %s %s: base %s, new %s" % (a["request"][0], a["request"][1],
                                                          a["status"], b["status"]))
        elif a != b:
            differ += 1
            if differ <= 20:
                print("DIFFERS:", json.dumps(a["request"])[:200])
                for k in ("status", "headers", "body"):
                    if a[k] != b[k]:
                        print("  %s: base %s" % (k, json.dumps(a[k])[:400]))
                        print("  %s: new  %s" % (k, json.dumps(b[k])[:400]))
    print("%d of %d answers identical%s" % (
        len(base) - differ - expected, len(base),
        ", %d of the new routes' differ" % expected if expected else ""))
    sys.exit(1 if doc_differs or differ or len(base) != len(new) else 0)


if __name__ == "__main__":
    main()
