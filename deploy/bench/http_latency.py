#!/usr/bin/env python3
"""Request latency of a real `needlerl serve` with two jobs training (issue 32).

Starts the daemon on a free loopback port with a fresh data directory, submits two long
PointReach2D priors, and measures with Python's http.client (the standard library, one client
at a time): GET /healthz and GET /api/v1/jobs/{id}, each on a new connection per request and on
one kept-alive connection. When wrk is installed (Debian's package), it then loads
GET /api/v1/jobs/{id} with 64 kept-alive connections as fast as they go (closed loop: at 64
connections the latency is 64 / throughput, Little's law). With --autocannon PATH (npm's
autocannon) it also holds 64 kept-alive connections at fixed overall rates (--rates), where the
latency is the server's own and not the queue the load tool builds. Prints one JSON object.

Usage: deploy/bench/http_latency.py PATH/TO/needlerl [--requests N] [--wrk-seconds S]
       [--autocannon node_modules/.bin/autocannon --rates 1000,2000,4000]
Not a test: timings depend on the machine and on what else runs on it.
"""
import argparse
import http.client
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time


def percentile(values, p):
    values = sorted(values)
    return values[min(len(values) - 1, int(p * len(values)))]


def summary(ms):
    return {"requests": len(ms), "p50_ms": round(percentile(ms, 0.5), 3),
            "p99_ms": round(percentile(ms, 0.99), 3), "mean_ms": round(statistics.mean(ms), 3)}


def start_daemon(binary, work):
    log = open(os.path.join(work, "daemon.log"), "w")
    os.makedirs(os.path.join(work, "web"), exist_ok=True)
    proc = subprocess.Popen([binary, "serve", "--listen", "127.0.0.1:0", "--data",
                             os.path.join(work, "data"), "--web", os.path.join(work, "web"),
                             "--workers", "2", "--log-level", "warn"],
                            stdout=log, stderr=subprocess.STDOUT)
    # The start-up line is at info; at warn nothing names the port, so find it in /proc.
    for _ in range(300):
        time.sleep(0.1)
        if proc.poll() is not None:
            sys.exit("the daemon exited at start; see " + log.name)
        out = subprocess.run(["ss", "-Hltnp"], capture_output=True, text=True).stdout
        for line in out.splitlines():
            if f"pid={proc.pid}," in line:
                return proc, int(re.search(r"127\.0\.0\.1:(\d+)", line).group(1))
    sys.exit("the daemon did not listen within 30 s")


def call(port, method, path, body=None):
    """One request on a connection of its own (the daemon closes idle kept-alive ones)."""
    conn = http.client.HTTPConnection("127.0.0.1", port)
    try:
        return request(conn, method, path, body)
    finally:
        conn.close()


def request(conn, method, path, body=None):
    headers = {"Content-Type": "application/json"} if body else {}
    conn.request(method, path, body=body, headers=headers)
    res = conn.getresponse()
    data = res.read()
    if res.status >= 300:
        sys.exit(f"{method} {path}: {res.status} {data[:200]!r}")
    return data


def measure(port, path, n, kept_alive):
    ms = []
    conn = http.client.HTTPConnection("127.0.0.1", port) if kept_alive else None
    for _ in range(n):
        c = conn or http.client.HTTPConnection("127.0.0.1", port)
        t0 = time.perf_counter()
        request(c, "GET", path)
        ms.append((time.perf_counter() - t0) * 1000)
        if not kept_alive:
            c.close()
    if conn:
        conn.close()
    return summary(ms)


def run_wrk(port, path, seconds):
    wrk = shutil.which("wrk")
    if not wrk:
        return {"skipped": "wrk is not installed (apt-get install wrk)"}
    out = subprocess.run([wrk, "-t", "2", "-c", "64", "-d", f"{seconds}s", "--latency",
                          f"http://127.0.0.1:{port}{path}"],
                         capture_output=True, text=True).stdout
    result = {"command": f"wrk -t 2 -c 64 -d {seconds}s --latency URL", "connections": 64}
    for label, key in (("50%", "p50"), ("90%", "p90"), ("99%", "p99")):
        m = re.search(rf"^\s*{re.escape(label)}\s+([\d.]+)(us|ms|s)\s*$", out, re.M)
        if m:
            scale = {"us": 0.001, "ms": 1, "s": 1000}[m.group(2)]
            result[key + "_ms"] = round(float(m.group(1)) * scale, 3)
    m = re.search(r"Requests/sec:\s+([\d.]+)", out)
    result["requests_per_s"] = float(m.group(1)) if m else None
    m = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    result["non_2xx"] = int(m.group(1)) if m else 0
    return result


def run_autocannon(autocannon, port, path, seconds, rate):
    out = subprocess.run([autocannon, "--json", "-c", "64", "-d", str(seconds), "--overallRate",
                          str(rate), f"http://127.0.0.1:{port}{path}"],
                         capture_output=True, text=True).stdout
    data = json.loads(out)
    lat = data["latency"]
    return {"command": f"autocannon -c 64 -d {seconds} --overallRate {rate} URL",
            "connections": 64, "offered_per_s": rate,
            "requests_per_s": round(data["requests"]["average"], 1),
            "p50_ms": lat["p50"], "p99_ms": lat["p99"], "max_ms": lat["max"],
            "non_2xx": data.get("non2xx", 0), "errors": data.get("errors", 0)}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("binary")
    parser.add_argument("--requests", type=int, default=400)
    parser.add_argument("--wrk-seconds", type=int, default=10)
    parser.add_argument("--autocannon", help="path to npm's autocannon binary")
    parser.add_argument("--rates", default="1000,2000,4000",
                        help="overall requests/s autocannon offers, comma-separated")
    args = parser.parse_args()
    work = tempfile.mkdtemp(prefix="needlerl-http-latency.")
    proc, port = start_daemon(os.path.abspath(args.binary), work)
    try:
        trainer = json.dumps({"kind": "prior", "preset": "smoke", "task": "PointReach2D",
                              "config": {"total_steps": 2000000}})
        ids = [json.loads(call(port, "POST", "/api/v1/jobs", trainer))["id"] for _ in range(2)]
        while json.loads(call(port, "GET", f"/api/v1/jobs/{ids[1]}"))["state"] != "running":
            time.sleep(0.1)
        job = f"/api/v1/jobs/{ids[0]}"
        report = {"binary": args.binary, "training": ids, "python_http_client": {}}
        for path in ("/healthz", job):
            report["python_http_client"][path] = {
                "fresh_connection_each": measure(port, path, args.requests, False),
                "one_kept_alive_connection": measure(port, path, args.requests, True)}
        report["wrk_get_job"] = run_wrk(port, job, args.wrk_seconds)
        if args.autocannon:
            report["autocannon_get_job"] = [
                run_autocannon(args.autocannon, port, job, args.wrk_seconds, int(rate))
                for rate in args.rates.split(",")]
        running = json.loads(call(port, "GET", "/api/v1/jobs?state=running"))["jobs"]
        report["still_training"] = len(running)
        for i in ids:
            call(port, "POST", f"/api/v1/jobs/{i}/cancel")
        print(json.dumps(report, indent=2))
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
