"""Batch planning on Dask against a plain loop of ``planner.plan``: 20,000 seed-sized plans, the same fields kept.

    .venv/bin/python bench/bench_batch.py [--items 20000] [--sweep]

The seed plan bodies (seeds 000-004, 101 samples each) repeated to ``--items``. Rows, each timed end to end
(iterator consumed, every item decoded to Python objects, as the loop's are):

- the loop: ``planner.plan(body)`` cut to FIELDS, in this process (1 core), run before and after the Dask
  rows; its mean is the reference;
- ``planner.batch(bodies, client=..., fields=FIELDS)`` on the default local cluster with 2 workers
  (``planner.batch.local_cluster``: a scheduler in this process and 2 ``python -m dask spec`` worker commands),
  started beforehand (its start is reported apart), then against a ``dask scheduler`` + 2 ``dask worker``
  processes started apart (tests/dask_cluster.py);
- full responses (no ``fields``: ~8-18 KB each), loop and local cluster, to show the cost of moving samples;
- ``planner.batch.run_file`` into a file with FIELDS, workers writing part files (the CLI's path).

Per-item overhead = (2 cores x batch time - loop time) / items: the worker and client time each item costs
beyond its planning; client CPU: this process's CPU time per item during the batch (what one client can
sustain: 1 / it items/s). ``--sweep`` adds fixed chunk sizes (the measurement behind TARGET_CHUNK_S).
Bar: the local cluster's row >= 1.4x the loop (aim 1.7x). The client, the scheduler and both workers share
the machine's 2 cores.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import orjson

REPOSITORY = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPOSITORY))

import planner  # noqa: E402
from planner.batch import ChunkSizer, local_cluster, prepare_process, run_file  # noqa: E402
from planner.kinds import Status  # noqa: E402
from tests.dask_cluster import running_cluster  # noqa: E402
from tests.seeds import SEED_000, SEED_001, SEED_002, SEED_003, SEED_004  # noqa: E402

FIELDS = ["duration", "time_scaling", "limits_check", "peaks"]
SEEDS = [SEED_000, SEED_001, SEED_002, SEED_003, SEED_004]
BAR, AIM = 1.4, 1.7


class ChunkSizes:
    """Records the chunk sizes the batches choose (wraps ``ChunkSizer.next``)."""

    def __init__(self) -> None:
        self.sizes: list[int] = []
        original = ChunkSizer.next

        def recording(sizer) -> int:
            size = original(sizer)
            self.sizes.append(size)
            return size

        ChunkSizer.next = recording

    def take(self) -> str:
        sizes, self.sizes = self.sizes, []
        if not sizes:
            return "-"
        steady = sizes[len(sizes) // 2 :]
        return f"{sizes[0]} then ~{round(statistics.median(steady))}"


def loop(bodies: list[dict], fields: list[str] | None) -> float:
    started = time.perf_counter()
    for body in bodies:
        response = planner.plan(body)
        if fields is not None:
            response = {name: response[name] for name in fields if name in response}
    return time.perf_counter() - started


def run_batch(bodies: list[dict], client, fields, chunk_size=None) -> float:
    started = time.perf_counter()
    count = sum(1 for item in planner.batch(bodies, client=client, fields=fields, chunk_size=chunk_size) if item["status"] == Status.OK)
    elapsed = time.perf_counter() - started
    assert count == len(bodies), f"{len(bodies) - count} items failed"
    return elapsed


def run_into_file(bodies: list[dict], client, fields) -> float:
    with tempfile.TemporaryDirectory() as directory:
        source, target = os.path.join(directory, "in.jsonl"), os.path.join(directory, "out.jsonl")
        with open(source, "wb") as handle:
            handle.writelines(orjson.dumps(body) + b"\n" for body in bodies)
        started = time.perf_counter()
        summary = run_file(source, target, client=client, fields=fields, progress=False)
        elapsed = time.perf_counter() - started
        assert summary.statuses.get(Status.OK) == len(bodies) and summary.part_files, summary.lines()
    return elapsed


class Row:
    """One configuration timed against the loop in interleaved rounds (loop, then batch, on the same items)."""

    def __init__(self, name: str, run, fields, bodies: list[dict], rounds: int, sizes: ChunkSizes) -> None:
        step = len(bodies) // rounds
        self.name, self.items = name, step * rounds
        self.loop_s, self.batch_s, self.client_cpu_s, ratios = 0.0, 0.0, 0.0, []
        for number in range(rounds):
            part = bodies[number * step : (number + 1) * step]
            looped = loop(part, fields)
            cpu = time.process_time()
            batched = run(part)
            self.client_cpu_s += time.process_time() - cpu
            self.loop_s += looped
            self.batch_s += batched
            ratios.append(looped / batched)
        self.ratio = statistics.median(ratios)
        self.spread = f"{min(ratios):.2f}-{max(ratios):.2f}"
        self.chunks = sizes.take()

    def line(self) -> str:
        overhead = (2 * self.batch_s - self.loop_s) / self.items
        return (
            f"{self.name:<58} {self.items / self.loop_s:>8.0f} {self.items / self.batch_s:>8.0f} {self.ratio:>6.2f}x {self.spread:>10}"
            f" {1e6 * overhead:>9.0f} us {1e6 * self.client_cpu_s / self.items:>9.0f} us  {self.chunks}"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (loop, then batch) the items are split into")
    parser.add_argument("--sweep", action="store_true", help="also fixed chunk sizes 50, 200, 500, 2000, 5000")
    args = parser.parse_args()
    import distributed

    bodies = [SEEDS[index % len(SEEDS)] for index in range(args.items)]
    planner.warm_up()
    for body in SEEDS:
        planner.plan(body)
    sizes = ChunkSizes()
    rows: list[Row] = []

    started = time.perf_counter()
    cluster = local_cluster(2)  # the default of planner.batch(bodies), sized to 2 workers
    client = distributed.Client(cluster)
    client.wait_for_workers(2, timeout=120)
    client.run(prepare_process)
    local_start = time.perf_counter() - started
    try:
        rows.append(Row("planner.batch, local cluster (2 workers)", lambda part: run_batch(part, client, FIELDS), FIELDS, bodies, args.rounds, sizes))
        rows.append(
            Row(
                "run_file into OUT, workers write part files, local cluster",
                lambda part: run_into_file(part, client, FIELDS),
                FIELDS,
                bodies,
                args.rounds,
                sizes,
            )
        )
        if args.sweep:
            for chunk_size in (50, 200, 500, 2000, 5000):  # 5000: one chunk per round, one worker (the summary path alone)
                run = lambda part, chunk_size=chunk_size: run_batch(part, client, FIELDS, chunk_size)  # noqa: E731
                rows.append(Row(f"planner.batch, local cluster, chunk_size={chunk_size}", run, FIELDS, bodies, args.rounds, sizes))
        rows.append(Row("full responses: planner.batch, local cluster", lambda part: run_batch(part, client, None), None, bodies, args.rounds, sizes))
    finally:
        client.close()
        cluster.close()
    started = time.perf_counter()
    with running_cluster(workers=2) as apart:
        apart_start = time.perf_counter() - started
        rows.append(
            Row(
                "planner.batch, scheduler + 2 workers started apart",
                lambda part: run_batch(part, apart.address, FIELDS),
                FIELDS,
                bodies,
                args.rounds,
                sizes,
            )
        )

    print(
        f"{args.items} seed plans (seeds 000-004, 101 samples), fields {','.join(FIELDS)} unless 'full'; {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}"
    )
    print(f"cluster start: local cluster {local_start:.2f} s, scheduler + workers apart {apart_start:.2f} s (not in the times below)")
    print(
        f"{'row (each against the loop, interleaved in ' + str(args.rounds) + ' rounds)':<58} {'loop/s':>8} {'batch/s':>8} {'ratio':>7} {'spread':>10} {'overhead':>12} {'client CPU':>12}  chunk size"
    )
    for row in rows:
        print(row.line())
    ratio = rows[0].ratio
    verdict = "met" if ratio >= BAR else "NOT met"
    print(f"bar: local cluster >= {BAR}x the loop: {ratio:.2f}x (median of rounds), {verdict}; aim {AIM}x: {'met' if ratio >= AIM else 'not met'}")
    return 0 if ratio >= BAR else 1


if __name__ == "__main__":
    sys.exit(main())
