#!/usr/bin/env python3
"""Security checks on a running `spreadsense serve`:
- off loopback a token is required: in a network namespace of its own (ip netns), the service
  refuses to listen on the namespace's address without --token, and with one every POST
  without the right Bearer token gets 401 while the right one gets 201;
- static files never leave their folder, whatever the encoding of `..`;
- request size and time limits: a body over 1 MiB gets 413, a client that stops sending is cut
  off, and trickling clients do not starve the others;
- no shell anywhere (tests/reliability/no_shell.sh).

Usage: security.py SPREADSENSE_BINARY [--short]
"""
import json
import os
import shutil
import select
import socket
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import Server, function_campaign  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
failures = []


def check(ok, what):
    print("  %-4s %s" % ("ok" if ok else "FAIL", what))
    if not ok:
        failures.append(what)


def raw(port, data, timeout=10, read=True):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        s.sendall(data)
        if not read:
            return b""
        out = b""
        while True:
            try:
                chunk = s.recv(65536)
            except socket.timeout:
                break
            if not chunk:
                break
            out += chunk
        return out
    finally:
        s.close()


def status_of(response):
    try:
        return int(response.split(b" ", 2)[1])
    except (IndexError, ValueError):
        return 0


CLIENT = r"""
import http.client, json, sys
host, port, token = sys.argv[1], int(sys.argv[2]), sys.argv[3]
spec = json.loads(sys.argv[4])
out = {}
def req(method, path, body=None, auth=None):
    c = http.client.HTTPConnection(host, port, timeout=10)
    h = {"Content-Type": "application/json"}
    if auth: h["Authorization"] = auth
    c.request(method, path, body=None if body is None else json.dumps(body), headers=h)
    r = c.getresponse(); text = r.read().decode()
    c.close()
    return r.status, text
out["get_health"] = req("GET", "/api/health")[0]
out["post_no_token"] = req("POST", "/api/campaigns", spec)
out["post_wrong_token"] = req("POST", "/api/campaigns", spec, "Bearer " + "x" * len(token))
out["post_token"] = req("POST", "/api/campaigns", spec, "Bearer " + token)[0]
print(json.dumps(out))
"""


def netns_token(binary, tmp):
    print("token off loopback (network namespace)")
    ns = "ss_sec_%d" % os.getpid()
    addr = "10.251.%d.1" % (os.getpid() % 250)
    if subprocess.run(["ip", "netns", "add", ns], capture_output=True).returncode != 0:
        print("  SKIPPED: ip netns add is not permitted here (needs root / CAP_SYS_ADMIN)")
        return "skipped"
    proc = None
    try:
        # nsenter enters the namespace's network only. `ip netns exec` also makes a mount
        # namespace and remounts / as a slave, which fails where / is no mount point (a
        # debootstrap chroot: "mount --make-rslave /" failed).
        inns = ["nsenter", "--net=/run/netns/" + ns]
        subprocess.run(inns + ["ip", "link", "set", "lo", "up"], check=True)
        subprocess.run(inns + ["ip", "addr", "add", addr + "/32", "dev", "lo"], check=True)
        db = os.path.join(tmp, "netns.db")
        env = {k: v for k, v in os.environ.items() if k != "SPREADSENSE_TOKEN"}
        r = subprocess.run(inns + [binary, "serve", "--db", db, "--bind", addr, "--port", "0"],
                           capture_output=True, text=True, timeout=30, env=env)
        check(r.returncode == 2 and "without a token" in r.stderr,
              "serve --bind %s without a token refuses to start (exit %d: %s)" %
              (addr, r.returncode, r.stderr.strip().splitlines()[0][:100] if r.stderr else ""))
        token = "netns-token-" + os.urandom(12).hex()
        proc = subprocess.Popen(inns + [binary, "serve", "--db", db, "--bind", addr, "--port", "0",
                                        "--token", token, "--workers", "1"],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env)
        line = proc.stdout.readline().decode()
        port = int(line.rsplit(":", 1)[1].strip().strip("/"))
        spec = function_campaign("netns", 3, 0.0)
        out = subprocess.run(inns + ["python3", "-c", CLIENT, addr, str(port), token, json.dumps(spec)],
                             capture_output=True, text=True, timeout=60)
        res = json.loads(out.stdout)
        check(res["get_health"] == 200, "GET /api/health on %s:%d answers 200 (reads need no token)" % (addr, port))
        st, body = res["post_no_token"]
        check(st == 401 and json.loads(body)["error"]["code"] == "unauthorized",
              "POST without Authorization: %d" % st)
        st, body = res["post_wrong_token"]
        check(st == 401, "POST with a wrong token of the right length: %d" % st)
        check(res["post_token"] == 201, "POST with the token: %d" % res["post_token"])
        return "ok"
    finally:
        if proc:
            proc.terminate()
            proc.wait(timeout=30)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def token_timing(binary, tmp, short):
    """Wrong tokens that differ from the right one in the first byte and in the last byte,
    interleaved: the medians are printed (a figure, not asserted: loopback noise dominates)."""
    print("token comparison time (figure)")
    token = "timing-token-" + "a" * 40
    s = Server(binary, os.path.join(tmp, "timing.db"), workers=1, extra=["--token", token]).start()
    try:
        first = "b" + token[1:]
        last = token[:-1] + "b"
        times = {"first": [], "last": []}
        n = 100 if short else 400
        body = b"{}"
        for i in range(2 * n):
            which = "first" if i % 2 == 0 else "last"
            t0 = time.perf_counter()
            st, _ = s.request("POST", "/api/campaigns", body,
                              {"Authorization": "Bearer " + (first if which == "first" else last)})
            times[which].append(time.perf_counter() - t0)
            if st != 401:
                check(False, "a wrong token got %d" % st)
                return
        med = {k: sorted(v)[len(v) // 2] * 1000 for k, v in times.items()}
        print("       %d requests each: median %.3f ms (first byte wrong) vs %.3f ms (last byte "
              "wrong)" % (n, med["first"], med["last"]))
    finally:
        s.stop()


def traversal(s):
    print("static files: no path traversal")
    targets = [
        "/../../../../etc/passwd", "/..%2f..%2f..%2fetc%2fpasswd", "/%2e%2e/%2e%2e/etc/passwd",
        "/%2E%2E/%2E%2E/etc/passwd", "/.%2e/.%2e/etc/passwd", "/%252e%252e/%252e%252e/etc/passwd",
        "/..%5c..%5cetc%5cpasswd", "/..\\..\\etc\\passwd", "/%c0%ae%c0%ae/%c0%ae%c0%ae/etc/passwd",
        "/%e0%80%ae%e0%80%ae/etc/passwd", "//etc/passwd", "/./../etc/passwd", "/index.html%00.js",
        "/sub/../../etc/passwd", "/..;/..;/etc/passwd", "/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
        "/.git/config", "/.env", "/%2e%2e", "/..%00/etc/passwd",
    ]
    leaked = 0
    for t in targets:
        resp = raw(s.port, ("GET %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n" % t).encode())
        st = status_of(resp)
        body = resp.split(b"\r\n\r\n", 1)[-1]
        if b"root:" in body or st == 200:
            leaked += 1
            print("       %s -> %d" % (t, st))
        elif not (400 <= st < 500):
            leaked += 1
            print("       %s -> %d (not a 4xx)" % (t, st))
    check(leaked == 0, "%d encoded ../ variants and hidden files: all refused with a 4xx" % len(targets))
    st, _ = s.request("GET", "/")
    check(st == 200, "the dashboard itself is still served: GET / -> %d" % st)


def limits(s, short):
    print("request size and time limits")
    big = b'{"name": "' + b"x" * (1 << 20) + b'"}'
    st, body = s.request("POST", "/api/campaigns", big)
    check(st == 413 and isinstance(body, dict) and body["error"]["code"] == "payload_too_large",
          "a 1 MiB + 14 B body: %d %s" % (st, body["error"]["code"] if isinstance(body, dict) else body[:60]))
    hdr = b"GET /api/health HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 20000 + b"\r\nConnection: close\r\n\r\n"
    st = status_of(raw(s.port, hdr))
    check(st in (400, 431) or st == 0, "a 20 kB header line: refused (%d)" % st)

    # A client that opens a connection and stops: cut off by the 5 s read timeout.
    t0 = time.time()
    c = socket.create_connection(("127.0.0.1", s.port), timeout=30)
    c.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")
    try:
        rest = c.recv(1024)
    except socket.timeout:
        rest = None
    waited = time.time() - t0
    c.close()
    check(rest is not None and waited < 8, "a client that stops mid-headers is cut off after %.1f s" % waited)

    # Idle connections that never send a byte hold no thread for long either.
    t0 = time.time()
    c = socket.create_connection(("127.0.0.1", s.port), timeout=30)
    try:
        c.recv(1024)
    except socket.timeout:
        pass
    idle = time.time() - t0
    c.close()
    check(idle < 8, "a connection that sends nothing is closed after %.1f s" % idle)

    # Many slow clients at once (more than the HTTP thread pool): the API still answers.
    n = 40
    slow = []
    for _ in range(n):
        c = socket.create_connection(("127.0.0.1", s.port), timeout=30)
        c.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n")
        slow.append(c)
    time.sleep(0.5)
    t0 = time.time()
    try:
        st, _ = s.request("GET", "/api/health", timeout=20)
    except OSError:
        st = 0
    latency = time.time() - t0
    check(st == 200 and latency < 1.0,
          "with %d clients stalled mid-headers, GET /api/health answers %d in %.3f s" % (n, st, latency))
    # A trickler (one header byte every 2 s, under the per-read timeout) is cut off by the
    # request time limit (10 s from the connection's opening) with a 408, not held for as long
    # as it likes. The short version trickles faster (every 0.5 s) against the same limit.
    for c in slow:
        c.close()
    pause = 0.5 if short else 2.0
    c = socket.create_connection(("127.0.0.1", s.port), timeout=30)
    c.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\nX-Slow: ")
    t0 = time.time()
    cut, reply = None, b""
    # Between bytes the client waits for the service's answer, so the time the answer came is
    # measured to the millisecond, not to the next failed send (one or two pauses later).
    while time.time() - t0 < 30 and cut is None:
        try:
            c.sendall(b"a")
        except OSError:  # closed before the answer was seen: it is waiting to be read
            cut = time.time() - t0
            break
        if select.select([c], [], [], pause)[0]:
            cut = time.time() - t0
    if cut is not None:
        try:
            reply = c.recv(4096)
        except OSError:
            pass
    c.close()
    # 10 s, plus the watchdog's tick (0.25 s) and this machine's scheduling.
    check(cut is not None and 9.5 < cut < 12 and reply.startswith(b"HTTP/1.1 408"),
          "a header trickled at 1 byte / %.1f s: %s, answer %r" % (
              pause, "cut off after %.2f s" % cut if cut is not None else "still connected after 30 s",
              reply.split(b"\r\n", 1)[0].decode("latin-1")))


def main():
    binary = sys.argv[1]
    short = "--short" in sys.argv
    tmp = tempfile.mkdtemp(prefix="ss_security_")
    r = subprocess.run([os.path.join(HERE, "no_shell.sh")], capture_output=True, text=True)
    print("no shell anywhere")
    check(r.returncode == 0, r.stdout.strip().splitlines()[-1] if r.stdout else r.stderr)
    netns_token(binary, tmp)
    token_timing(binary, tmp, short)
    s = Server(binary, os.path.join(tmp, "sec.db"), workers=1).start()
    try:
        traversal(s)
        limits(s, short)
        st, _ = s.request("GET", "/api/health")
        check(st == 200 and s.alive(), "the service is healthy after all of it")
    finally:
        s.stop()
    shutil.rmtree(tmp, ignore_errors=True)
    print("security: %s" % ("all checks passed" if not failures else "%d FAILED" % len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
