"""Load runs on loopback against ``planner serve`` (a free 127.0.0.1 port, stopped afterwards).

    .venv/bin/python bench/bench_load.py [--duration 60] [--workers 1 2] [--clients 16]
    .venv/bin/python bench/bench_load.py --duration 5          # smoke run
    .venv/bin/python bench/bench_load.py --mode heavy [--heavy 60] [--rounds 3] [--deadline 2]
    .venv/bin/python bench/bench_load.py --mode robot [--rounds 3]

Mixed (default): 16 concurrent keep-alive clients for 60 s, the worked problems mixed with ~5% bad bodies,
for each ``--workers`` count; prints requests/s, p50/p99 latency, errors (valid requests not answered 200,
bad ones not answered 4xx) and the RSS of the server's process tree (uvicorn, its workers, forkservers and
solver workers) at start and end. Exit code 1 if any error was counted.

``--mode heavy`` (admission control): ``--heavy`` min-time requests that each need more than the
deadline arrive at once, ``--rounds`` times, while two keep-alive clients (processes of their own) post
cheap seed plans, timed from the first burst to the end of the last. Prints the heavy answers by status,
the latest 503 after its request was sent (bar: deadline + 1 s) and the cheap plans' p50/p99 (bar: p99
<= 250 ms); exit code 1 if a bar is missed.

``--mode robot`` (robot work stays off the event loop): ``--rounds`` bursts of 6 heavy robot plans (a 2-joint DH
robot's quintic at 100,000 samples: forward kinematics, Jacobian and SVD per sample) and the 2 large URDF bodies of
the hardening review (a 1.1 MB star of 6,500 revolute joints, a 566 KB chain of 5,000 fixed joints), while two
keep-alive clients post cheap seed plans and a third process polls ``/healthz`` every 50 ms. Prints the heavy
answers by status, the cheap plans' p50/p99 (bar: p99 <= 250 ms) and the slowest ``/healthz`` (bar: <= 0.5 s);
exit code 1 if a bar is missed or the server stopped answering.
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
from tests.api.test_memory import tree_rss_bytes  # noqa: E402
from tests.live_server import running_server  # noqa: E402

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


HEAVY_MIN_TIME = {
    "method": "cubic_spline",
    "times": list(range(300)),
    "positions": [(-1) ** k * 10.0 for k in range(300)],
    "limits": {"velocity": 5, "acceleration": 20},
    "methods": ["toppra"],
    "toppra": {"gridpoints": 20_000},
}
"""TOPP-RA at its 20,000-gridpoint cap on 300 knots: about 2.5 s here, in C and not interruptible, so with the
default --deadline of 2 s every admitted one holds its worker until the deadline kills it (an anytime method,
optimized durations, would answer by the deadline instead)."""
CHEAP_PLANS = [problems.get("seed-000-four-three-four")["body"], problems.get("min-time-seed-001")["body"]]
HEAVY_CHEAP_CLIENTS = 2
CHEAP_P99_BAR_S = 0.250
LATE_503_MARGIN_S = 1.0


def _cheap_client(base_url: str, index: int, measuring, done, results) -> None:
    """A keep-alive client posting cheap seed plans until ``done``; (start [s, perf_counter], latency [s], status)
    of those sent while ``measuring`` go to ``results``. Runs in a process of its own, so the heavy clients'
    threads never delay it (one interpreter lock would add their parsing to its latencies)."""
    bodies = [json.dumps(b).encode() for b in CHEAP_PLANS]
    mine = []
    with httpx.Client(base_url=base_url, timeout=60, headers={"content-type": "application/json"}) as http:
        k = index
        while not done.is_set():
            started = time.perf_counter()
            try:
                status = http.post("/v1/plan", content=bodies[k % len(bodies)]).status_code
            except httpx.HTTPError as error:
                status = type(error).__name__
            if measuring.is_set():
                mine.append((started, time.perf_counter() - started, status))
            k += 1
            time.sleep(0.01)
    results.put(mine)


def run_heavy(port: int, heavy: int, deadline_s: float, rounds: int) -> dict:
    """``rounds`` bursts of ``heavy`` concurrent heavy min-time requests (one connection each; the next burst when
    every answer of the last is in), while cheap plans are timed from the first burst to the end of the last."""
    import multiprocessing

    base_url = f"http://127.0.0.1:{port}"
    heavy_body = json.dumps(HEAVY_MIN_TIME).encode()
    outcomes: list[tuple[object, float, str]] = []
    lock = threading.Lock()
    context = multiprocessing.get_context("fork")
    measuring, done, results = context.Event(), context.Event(), context.Queue()
    go = threading.Barrier(heavy + 1)

    def heavy_client() -> None:
        with httpx.Client(base_url=base_url, timeout=3 * deadline_s + 60, headers={"content-type": "application/json"}) as http:
            for _ in range(rounds):
                go.wait()
                started = time.perf_counter()
                try:
                    response = http.post("/v1/min-time", content=heavy_body)
                    status, kind = response.status_code, response.json()["detail"][0]["type"] if response.status_code >= 400 else "ok"
                except (httpx.HTTPError, ValueError, KeyError, IndexError) as error:  # no answer, or not the JSON error shape
                    status, kind = type(error).__name__, "transport"
                with lock:
                    outcomes.append((status, time.perf_counter() - started, kind))
                go.wait()  # the burst is over when every client has its answer

    cheap_processes = [
        context.Process(target=_cheap_client, args=(base_url, i, measuring, done, results), daemon=True) for i in range(HEAVY_CHEAP_CLIENTS)
    ]
    heavy_threads = [threading.Thread(target=heavy_client, daemon=True) for _ in range(heavy)]
    for worker in cheap_processes + heavy_threads:
        worker.start()
    time.sleep(1.0)  # the cheap clients' connections are open and warm before the first burst
    first_burst = time.perf_counter()
    measuring.set()
    for _ in range(rounds):
        go.wait()  # start of a burst
        go.wait()  # its end
    heavy_elapsed = time.perf_counter() - first_burst
    done.set()
    cheap = [row for _ in cheap_processes for row in results.get(timeout=60)]
    for worker in cheap_processes + heavy_threads:
        worker.join(timeout=60)
    latencies = sorted(latency for _, latency, _ in cheap)
    by_kind: dict[str, int] = {}
    for status, _, kind in outcomes:
        by_kind[f"{status} {kind}"] = by_kind.get(f"{status} {kind}", 0) + 1
    return {
        "heavy": len(outcomes),
        "heavy_s": heavy_elapsed,
        "by_kind": by_kind,
        "latest_503_s": max((t for status, t, _ in outcomes if status == 503), default=None),
        "latest_s": max((t for _, t, _ in outcomes), default=None),
        "cheap": len(latencies),
        "cheap_p50_ms": 1e3 * statistics.median(latencies) if latencies else float("nan"),
        "cheap_p99_ms": 1e3 * latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))] if latencies else float("nan"),
        "cheap_max_ms": 1e3 * latencies[-1] if latencies else float("nan"),
        "cheap_errors": [status for _, _, status in cheap if status != 200],
        "cheap_worst": sorted(((t - first_burst, latency) for t, latency, _ in cheap), key=lambda pair: -pair[1])[:6],
    }


ROBOT_PLAN = {
    "method": "quintic",
    "times": [0, 2],
    "start": {"position": [0.0, 0.0]},
    "goal": {"position": [1.0, -0.5]},
    "samples": 100_000,
    "robot": {"dh": {"joints": [{"type": "revolute", "a": 1.0}, {"type": "revolute", "a": 0.8}]}},
}
"""A 2-joint planar arm's quintic sampled 100,000 times: each sample costs a forward kinematics, a Jacobian and an
SVD for the task-space report (about 5 s in all here)."""
HEALTHZ_BAR_S = 0.5
HEALTHZ_POLL_S = 0.05


def star_urdf(joints: int = 6_500) -> str:
    """A URDF star: ``joints`` revolute joints from one base link (about 1.1 MB for 6,500)."""
    parts = ['<robot name="star"><link name="base"/>']
    for i in range(joints):
        parts.append(
            f'<link name="l{i}"/><joint name="j{i}" type="revolute"><parent link="base"/><child link="l{i}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>'
        )
    return "".join(parts) + "</robot>"


def chain_urdf(links: int = 5_000) -> str:
    """A URDF chain of ``links`` fixed joints a{i} -> a{i+1} (about 566 KB for 5,000): deep enough to overflow a recursive parser."""
    parts = ['<robot name="chain"><link name="a0"/>']
    for i in range(links):
        parts.append(f'<link name="a{i + 1}"/><joint name="f{i}" type="fixed"><parent link="a{i}"/><child link="a{i + 1}"/></joint>')
    return "".join(parts) + "</robot>"


def robot_bodies() -> list[tuple[str, bytes]]:
    """The heavy requests of ``--mode robot``: 6 heavy robot plans and the 2 large URDF bodies."""
    one_joint = {"method": "quintic", "times": [0, 1], "start": {"position": [0.0]}, "goal": {"position": [1.0]}}
    star = {**one_joint, "robot": {"urdf": star_urdf(), "tip": "l0"}}
    chain = {**one_joint, "robot": {"urdf": chain_urdf(), "tip": "a5000"}}
    return [("/v1/plan", json.dumps(ROBOT_PLAN).encode())] * 6 + [("/v1/plan", json.dumps(star).encode()), ("/v1/plan", json.dumps(chain).encode())]


def _healthz_poller(base_url: str, done, results) -> None:
    """Poll /healthz every HEALTHZ_POLL_S until ``done``; the latencies [s] (or error names) go to ``results``."""
    mine = []
    with httpx.Client(base_url=base_url, timeout=30) as http:
        while not done.is_set():
            started = time.perf_counter()
            try:
                status = http.get("/healthz").status_code
            except httpx.HTTPError as error:
                status = type(error).__name__
            mine.append((time.perf_counter() - started, status))
            time.sleep(HEALTHZ_POLL_S)
    results.put(mine)


def run_robot(port: int, rounds: int) -> dict:
    """``rounds`` bursts of the robot bodies at once (one connection each), cheap plans and /healthz timed throughout."""
    import multiprocessing

    base_url = f"http://127.0.0.1:{port}"
    heavy = robot_bodies()
    outcomes: list[tuple[str, object, float]] = []
    lock = threading.Lock()
    context = multiprocessing.get_context("fork")
    measuring, done, results, health = context.Event(), context.Event(), context.Queue(), context.Queue()
    go = threading.Barrier(len(heavy) + 1)

    def heavy_client(index: int) -> None:
        endpoint, body = heavy[index]
        label = "robot plan" if index < 6 else ("urdf star" if index == 6 else "urdf chain")
        with httpx.Client(base_url=base_url, timeout=120, headers={"content-type": "application/json"}) as http:
            for _ in range(rounds):
                go.wait()
                started = time.perf_counter()
                try:
                    status = http.post(endpoint, content=body).status_code
                except httpx.HTTPError as error:
                    status = type(error).__name__
                with lock:
                    outcomes.append((label, status, time.perf_counter() - started))
                go.wait()

    cheap_processes = [
        context.Process(target=_cheap_client, args=(base_url, i, measuring, done, results), daemon=True) for i in range(HEAVY_CHEAP_CLIENTS)
    ]
    poller = context.Process(target=_healthz_poller, args=(base_url, done, health), daemon=True)
    heavy_threads = [threading.Thread(target=heavy_client, args=(i,), daemon=True) for i in range(len(heavy))]
    for worker in [*cheap_processes, poller, *heavy_threads]:
        worker.start()
    time.sleep(1.0)
    first_burst = time.perf_counter()
    measuring.set()
    for _ in range(rounds):
        go.wait()
        go.wait()
    elapsed = time.perf_counter() - first_burst
    done.set()
    cheap = [row for _ in cheap_processes for row in results.get(timeout=60)]
    polls = health.get(timeout=60)
    for worker in [*cheap_processes, poller, *heavy_threads]:
        worker.join(timeout=60)
    latencies = sorted(latency for _, latency, _ in cheap)
    by_kind: dict[str, int] = {}
    for label, status, _ in outcomes:
        by_kind[f"{label} {status}"] = by_kind.get(f"{label} {status}", 0) + 1
    return {
        "heavy": len(outcomes),
        "elapsed_s": elapsed,
        "by_kind": by_kind,
        "slowest_heavy_s": max((t for _, _, t in outcomes), default=float("nan")),
        "cheap": len(latencies),
        "cheap_p50_ms": 1e3 * statistics.median(latencies) if latencies else float("nan"),
        "cheap_p99_ms": 1e3 * latencies[min(len(latencies) - 1, int(0.99 * len(latencies)))] if latencies else float("nan"),
        "cheap_errors": [status for _, _, status in cheap if status != 200],
        "healthz": len(polls),
        "healthz_max_s": max((t for t, _ in polls), default=float("nan")),
        "healthz_errors": [status for _, status in polls if status != 200],
    }


def main_robot(args) -> int:
    with running_server(workers=1) as live:
        result = run_robot(live.port, args.rounds)
    heavy = len(robot_bodies())
    print(
        f"{args.rounds} x ({heavy - 2} robot plans of 100,000 samples + 2 large URDF bodies) at once, {HEAVY_CHEAP_CLIENTS} cheap seed-plan clients, "
        f"/healthz every {1e3 * HEALTHZ_POLL_S:g} ms (cpu count {os.cpu_count()}; clients and server share the machine)"
    )
    print(f"  heavy answers: {result['by_kind']} in {result['elapsed_s']:.1f} s; slowest {result['slowest_heavy_s']:.2f} s")
    statuses = [key.rsplit(" ", 1)[1] for key in result["by_kind"]]
    answered = result["heavy"] == args.rounds * heavy and all(status.isdigit() and status != "500" for status in statuses)
    cheap_ok = result["cheap_p99_ms"] <= 1e3 * CHEAP_P99_BAR_S and not result["cheap_errors"]
    health_ok = result["healthz_max_s"] <= HEALTHZ_BAR_S and not result["healthz_errors"]
    print(
        f"  cheap plans: {result['cheap']} requests, p50 {result['cheap_p50_ms']:.1f} ms, p99 {result['cheap_p99_ms']:.1f} ms "
        f"(bar p99 <= {1e3 * CHEAP_P99_BAR_S:g} ms) {'ok' if cheap_ok else 'MISSED'}"
        f"{'; errors ' + str(result['cheap_errors'][:5]) if result['cheap_errors'] else ''}"
    )
    print(
        f"  /healthz: {result['healthz']} polls, slowest {1e3 * result['healthz_max_s']:.0f} ms (bar <= {1e3 * HEALTHZ_BAR_S:g} ms) "
        f"{'ok' if health_ok else 'MISSED'}{'; errors ' + str(result['healthz_errors'][:5]) if result['healthz_errors'] else ''}"
    )
    return 0 if answered and cheap_ok and health_ok else 1


def main_heavy(args) -> int:
    env = {"PLANNER_REQUEST_DEADLINE_S": f"{args.deadline:g}"}
    with running_server(env=env, workers=1) as live:
        result = run_heavy(live.port, args.heavy, args.deadline, args.rounds)
    print(
        f"{args.rounds} x {args.heavy} heavy min-time requests at once + {HEAVY_CHEAP_CLIENTS} cheap seed-plan clients, deadline {args.deadline:g} s "
        f"(cpu count {os.cpu_count()}; clients and server share the machine)"
    )
    print(f"  heavy answers: {result['by_kind']} in {result['heavy_s']:.1f} s; latest answer {result['latest_s']:.2f} s after its request")
    if result["heavy"] != args.rounds * args.heavy:
        print(f"  MISSED: {args.rounds * args.heavy - result['heavy']} heavy requests got no answer")
    late = result["latest_503_s"]
    late_ok = late is None or late <= args.deadline + LATE_503_MARGIN_S
    print(
        f"  latest 503: {'-' if late is None else f'{late:.2f} s'} after its request (bar <= {args.deadline + LATE_503_MARGIN_S:g} s) "
        f"{'ok' if late_ok else 'MISSED'}"
    )
    cheap_ok = result["cheap_p99_ms"] <= 1e3 * CHEAP_P99_BAR_S and not result["cheap_errors"]
    print(
        f"  cheap plans: {result['cheap']} requests, p50 {result['cheap_p50_ms']:.1f} ms, p99 {result['cheap_p99_ms']:.1f} ms, "
        f"max {result['cheap_max_ms']:.1f} ms (bar p99 <= {1e3 * CHEAP_P99_BAR_S:g} ms) {'ok' if cheap_ok else 'MISSED'}"
        f"{'; errors ' + str(result['cheap_errors'][:5]) if result['cheap_errors'] else ''}"
    )
    print("  slowest cheap plans (s after the first burst: ms):", ", ".join(f"{t:.2f}: {1e3 * d:.0f}" for t, d in result["cheap_worst"]))
    return 0 if late_ok and cheap_ok and result["heavy"] == args.rounds * args.heavy else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of load (default 60; 5 for a smoke run)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="uvicorn worker counts to run, one after the other (default 1 2)")
    parser.add_argument("--clients", type=int, default=16, help="concurrent keep-alive clients (default 16)")
    parser.add_argument("--max-requests", type=int, default=200_000, help="stop after this many requests in total")
    parser.add_argument(
        "--mode",
        choices=["mixed", "heavy", "robot"],
        default="mixed",
        help="mixed: the seed load (default); heavy: admission control; robot: heavy robot plans and large URDF bodies beside cheap plans",
    )
    parser.add_argument("--heavy", type=int, default=60, help="--mode heavy: heavy min-time requests sent at once (default 60)")
    parser.add_argument("--rounds", type=int, default=3, help="--mode heavy or robot: bursts, one after the other (default 3)")
    parser.add_argument(
        "--deadline", type=float, default=2.0, help="--mode heavy: PLANNER_REQUEST_DEADLINE_S of the server (default 2, below one heavy request)"
    )
    args = parser.parse_args()
    if args.mode == "heavy":
        if not (1 <= args.heavy <= 500 and 0 < args.deadline <= 120 and 1 <= args.rounds <= 20):
            parser.error("--heavy must be in [1, 500], --deadline in (0, 120] s and --rounds in [1, 20]")
        return main_heavy(args)
    if args.mode == "robot":
        if not 1 <= args.rounds <= 20:
            parser.error("--rounds must be in [1, 20]")
        return main_robot(args)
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

    print(
        f"{args.clients} keep-alive clients, {args.duration:g} s, {BAD_FRACTION:.0%} bad bodies, {len(valid_requests())} worked problems "
        f"(cpu count {os.cpu_count()}; clients and server share the machine)"
    )
    print(
        f"{'workers':>7} {'requests':>9} {'req/s':>8} {'p50 ms':>8} {'p99 ms':>8} {'valid':>7} {'bad':>5} {'errors':>6} {'RSS start MB':>12} {'RSS end MB':>10}"
    )
    failed = False
    for workers, r, start, end in rows:
        print(
            f"{workers:>7} {r['requests']:>9} {r['rps']:>8.1f} {r['p50_ms']:>8.2f} {r['p99_ms']:>8.1f} {r['valid']:>7} {r['bad']:>5} "
            f"{len(r['errors']):>6} {start / 2**20:>12.0f} {end / 2**20:>10.0f}"
        )
        for error in r["errors"][:5]:
            print("   error:", error)
        failed = failed or bool(r["errors"])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
