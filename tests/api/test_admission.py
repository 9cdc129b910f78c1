"""Issue 12, defect 5: admission control. Worker-bound requests wait in a bounded queue, a full queue is an
immediate 503 with Retry-After, the deadline counts from arrival, and cheap plans never wait behind the pool."""

from __future__ import annotations

import asyncio
import statistics
import threading
import time

import httpx
import pytest

from api.pool import SolverPool, budget_margin_s
from planner.errors import RequestDeadlineExceeded, SolverQueueFull, WorkerUnavailable
from tests.live_server import running_server
from tests.pool_faults import TEST_TASKS
from tests.seeds import SEED_000, SEED_001
from tests.slow_app import LATE_S, LOADED_MACHINE_S, SLEEP_PAST_ANY_DEADLINE_S, SLEEP_ROUTE

HOLD_S = 2.0
"""How long each of the queue test's tasks sleeps [s]: far longer than the refusal takes, even on a loaded machine."""


def test_a_full_queue_is_refused_at_once_and_frees_up():
    pool = SolverPool(1, deadline_s=30.0, queue_size=2, tasks=TEST_TASKS)
    try:
        pool.start()
        answers = []
        threads = [threading.Thread(target=lambda: answers.append(pool.run("sleep", HOLD_S))) for _ in range(3)]
        for thread in threads:  # one runs, two wait
            thread.start()
        assert wait_for(lambda: pool.status()["busy"] == 1 and pool.status()["queued"] == 2)
        started = time.monotonic()
        with pytest.raises(SolverQueueFull, match="all 1 solver workers are busy and the queue of 2 waiting requests is full"):
            pool.run("sleep", 0.0)
        assert time.monotonic() - started < HOLD_S / 2  # refused, not parked until the running task ends
        for thread in threads:
            thread.join()
        assert answers == [HOLD_S, HOLD_S, HOLD_S]
        assert pool.run("sleep", 0.0) == 0.0  # room again
    finally:
        pool.close()


def test_the_deadline_counts_from_arrival():
    """A request that arrived 3 s ago, on a pool with a 4 s deadline, waits about 1 s (not 4) for a busy worker."""
    pool = SolverPool(1, deadline_s=4.0, queue_size=4, tasks=TEST_TASKS)
    try:
        pool.start()
        holder = threading.Thread(target=lambda: pytest.raises(RequestDeadlineExceeded, pool.run, "sleep", SLEEP_PAST_ANY_DEADLINE_S))
        holder.start()
        assert wait_for(lambda: pool.status()["busy"] == 1)

        async def late_arrival() -> float:
            started = time.monotonic()
            with pytest.raises(WorkerUnavailable, match="stayed busy for the whole request deadline of 4 s"):
                await pool.run_async("sleep", 0.0, arrival=started - 3.0)
            return time.monotonic() - started

        waited = asyncio.run(late_arrival())
        assert 0.9 <= waited < 2.5, waited  # the 1 s left of its deadline (a loaded machine's scheduling), never the whole 4 s
        holder.join()
    finally:
        pool.close()


def test_a_task_is_given_the_time_left_before_its_deadline():
    deadline_s, late_s, slack_s = 8.0, 3.0, 1.0  # slack: submission to sending on a loaded machine; below late_s, so both are told apart
    pool = SolverPool(1, deadline_s=deadline_s, tasks=TEST_TASKS)
    try:
        pool.start()
        fresh = asyncio.run(pool.run_async("budget"))
        late = asyncio.run(pool.run_async("budget", arrival=time.monotonic() - late_s))
        margin = budget_margin_s(deadline_s)
        assert deadline_s - margin - slack_s <= fresh <= deadline_s - margin
        assert deadline_s - late_s - margin - slack_s <= late <= deadline_s - late_s - margin
    finally:
        pool.close()


def wait_for(condition, timeout_s: float = LOADED_MACHINE_S) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


HEAVY_COUNT = 45
"""More heavy requests than anyio's 40 threads: the old routes, plain ``def``, each held one while waiting."""
REAL_DEADLINE_S = 8.0
QUEUE_SIZE = 2


def test_heavy_requests_queue_boundedly_and_cheap_plans_are_not_starved():
    """45 requests that each sleep 600 s in a worker (slow by construction: the one running holds the only worker for
    the whole deadline) arrive at once: one runs, QUEUE_SIZE wait, the rest are refused at once; every answer comes by
    the deadline; cheap plans are served throughout, never behind the pool (that would take the whole deadline)."""
    env = {"PLANNER_SOLVER_WORKERS": "1", "PLANNER_SOLVER_QUEUE_SIZE": str(QUEUE_SIZE), "PLANNER_REQUEST_DEADLINE_S": str(REAL_DEADLINE_S)}
    with running_server(env=env, sleep_route=True) as live:
        outcomes, cheap = [], []
        lock = threading.Lock()
        go = threading.Barrier(HEAVY_COUNT + 1)
        done = threading.Event()

        def heavy() -> None:
            with httpx.Client(base_url=live.base_url, timeout=60) as http:
                go.wait()
                started = time.monotonic()
                response = http.post(SLEEP_ROUTE, params={"seconds": SLEEP_PAST_ANY_DEADLINE_S})
                with lock:
                    outcomes.append(
                        (
                            response.status_code,
                            time.monotonic() - started,
                            response.headers.get("retry-after"),
                            response.json()["detail"][0]["type"] if response.status_code != 200 else "ok",
                        )
                    )

        def cheap_plans() -> None:
            with httpx.Client(base_url=live.base_url, timeout=60) as http:
                k = 0
                while not done.is_set():
                    started = time.monotonic()
                    response = http.post("/v1/plan", json=(SEED_000, SEED_001)[k % 2])
                    assert response.status_code == 200
                    with lock:
                        cheap.append(time.monotonic() - started)
                    k += 1
                    time.sleep(0.02)

        threads = [threading.Thread(target=heavy) for _ in range(HEAVY_COUNT)]
        cheap_thread = threading.Thread(target=cheap_plans)
        for thread in threads:
            thread.start()
        cheap_thread.start()
        go.wait()
        for thread in threads:
            thread.join(timeout=120)
        done.set()
        cheap_thread.join(timeout=60)

    assert len(outcomes) == HEAVY_COUNT
    refused = [o for o in outcomes if o[3] == "solver_queue_full"]
    admitted = [o for o in outcomes if o[3] != "solver_queue_full"]
    assert len(admitted) == 1 + QUEUE_SIZE  # one running, QUEUE_SIZE waiting (none frees up: each would sleep 600 s); the rest refused
    assert len(refused) == HEAVY_COUNT - 1 - QUEUE_SIZE
    # refused at once: well before the deadline a parked request would wait (a loaded machine takes its time to refuse 42)
    assert all(status == 503 and retry == "1" and seconds < REAL_DEADLINE_S / 2 for status, seconds, retry, _ in refused), refused
    # every answer by the deadline counted from arrival, plus the pool's grace for the kill and a loaded machine's scheduling
    assert max(seconds for _, seconds, _, _ in outcomes) <= REAL_DEADLINE_S + LATE_S, sorted(outcomes, key=lambda o: -o[1])[:3]
    assert {(status, kind) for status, _, _, kind in admitted} <= {(503, "request_deadline"), (503, "worker_unavailable")}, admitted
    # the cheap plans kept their pace (bench_load --mode heavy holds the 250 ms p99 bar; this shared machine is noisier):
    # one that waited behind the pool would take the whole deadline
    assert len(cheap) >= 20
    assert statistics.median(cheap) < 0.5 and max(cheap) < REAL_DEADLINE_S / 2, (statistics.median(cheap), max(cheap))
