"""Load run: 16 concurrent keep-alive clients for 60 s on loopback, seed problems mixed with ~5% bad bodies.

    .venv/bin/python bench/bench_load.py [--duration 60] [--workers 1] [--clients 16]
    .venv/bin/python bench/bench_load.py --duration 5          # smoke run

Starts ``planner serve --workers N`` on a free 127.0.0.1 port, runs the clients until the duration is up
(each stops by itself; the run is bounded by --duration and --max-requests), stops the server, and prints
requests/s, p50/p99 latency, errors (valid requests not answered 200, bad ones not answered 4xx) and the
RSS of the server's process tree (uvicorn, its workers, forkservers and solver workers) at start and end.
Exit code 1 if any error was counted.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import threading
import time
from pathlib import Path

import httpx

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

import problems  # noqa: E402
from tests.live_server import running_server  # noqa: E402
from tests.api.test_memory import tree_rss_bytes  # noqa: E402

BAD_FRACTION = 0.05
BAD_BODIES = [
    ("/v1/plan", b'{"method": "cubic_spline", "times": [0, 1'),
    ("/v1/plan", b'{"method": "cubic_spline", "times": [0, NaN, 2], "positions": [0, 1, 0]}'),
    ("/v1/plan", b"[" * 5_000 + b"]" * 5_000),
    ("/v1/plan", b'{"method": "cubic_spline", "times": [0, 2, 1], "positions": [0, 1, 0]}'),
    ("/v1/plan", b'{"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "samples": 1000000000}'),
    ("/v1/min-time", b'{"method": "quintic", "times": [0, 1], "start": {"position": 0}, "goal": {"position": 1}}'),
    ("/v1/plan", b'{"method": "bezier"}'),
]


def valid_requests() -> list[tuple[str, bytes]]:
    """Every worked problem of the library as (endpoint, body)."""
    return [(p["endpoint"], json.dumps(p["body"]).encode()) for p in problems.all_problems().values()]


def run_load(port: int, clients: int, duration_s: float, max_requests: int, seed: int = 6) -> dict:
    valid, latencies, errors = valid_requests(), [], []
    lock = threading.Lock()
    counts = {"valid": 0, "bad": 0}
    stop_at = time.perf_counter() + duration_s

    def client(index: int) -> None:
        chooser = random.Random(seed + index)
        mine, wrong = [], []
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60, headers={"content-type": "application/json"}) as http:
            while time.perf_counter() < stop_at and len(mine) < max_requests // clients:
                bad = chooser.random() < BAD_FRACTION
                endpoint, body = chooser.choice(BAD_BODIES if bad else valid)
                started = time.perf_counter()
                try:
                    status = http.post(endpoint, content=body).status_code
                except httpx.HTTPError as error:
                    status = f"{type(error).__name__}"
                mine.append(time.perf_counter() - started)
                ok = (isinstance(status, int) and 400 <= status < 500) if bad else status == 200
                if not ok:
                    wrong.append((endpoint, "bad" if bad else "valid", status))
                with lock:
                    counts["bad" if bad else "valid"] += 1
        with lock:
            latencies.extend(mine)
            errors.extend(wrong)

    threads = [threading.Thread(target=client, args=(i,), daemon=True) for i in range(clients)]
    began = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=duration_s + 120)
    elapsed = time.perf_counter() - began
    latencies.sort()
    return {
        "requests": len(latencies),
        "rps": len(latencies) / elapsed,
        "p50_ms": 1e3 * statistics.median(latencies),
        "p99_ms": 1e3 * latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))],
        "valid": counts["valid"],
        "bad": counts["bad"],
        "errors": errors,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of load (default 60; 5 for a smoke run)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="uvicorn worker counts to run, one after the other (default 1 2)")
    parser.add_argument("--clients", type=int, default=16, help="concurrent keep-alive clients (default 16)")
    parser.add_argument("--max-requests", type=int, default=200_000, help="stop after this many requests in total")
    args = parser.parse_args()
    if not 0 < args.duration <= 600:
        parser.error("--duration must be in (0, 600] s")

    rows = []
    for workers in args.workers:
        with running_server(workers=workers, settle_s=1.0 * workers) as live:
            port, pid = live.port, live.pid
            rss_start = tree_rss_bytes(pid)
            result = run_load(port, args.clients, args.duration, args.max_requests)
            time.sleep(2)
            rss_end = tree_rss_bytes(pid)
        rows.append((workers, result, rss_start, rss_end))

    print(f"{args.clients} keep-alive clients, {args.duration:g} s, {BAD_FRACTION:.0%} bad bodies, {len(valid_requests())} worked problems "
          f"(cpu count {os.cpu_count()}; clients and server share the machine)")
    print(f"{'workers':>7} {'requests':>9} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8} {'valid':>7} {'bad':>5} {'errors':>6} {'RSS start MB':>12} {'RSS end MB':>10}")
    failed = False
    for workers, r, start, end in rows:
        print(f"{workers:>7} {r['requests']:>9} {r['rps']:>8.1f} {r['p50_ms']:>8.2f} {r['p99_ms']:>8.1f} {r['valid']:>7} {r['bad']:>5} "
              f"{len(r['errors']):>6} {start / 2**20:>12.0f} {end / 2**20:>10.0f}")
        for error in r["errors"][:5]:
            print("   error:", error)
        failed = failed or bool(r["errors"])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
