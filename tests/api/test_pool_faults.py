"""Issue 12, defect 4: whatever a task or the pipe does, the solver pool returns to full strength.

Faults inside the worker come from ``tests.pool_faults.misbehave`` (a test task, added to the pool's table); faults
on the server's side of the pipe are injected by wrapping the slots' connection objects in-process. After
each one: every slot holds a live worker, the broken one has been replaced (or kept, when the fault did
not touch the pipe), and a real min-time request answers seed 003's uniform duration, 2.4028 s.

Nothing here depends on this machine's speed: the only fault answered by the deadline is ``hang`` (it never ends by
itself), the deadline leaves room for a replacement's warm-up on a loaded machine (the ``exit`` fault runs on two
workers), and every wait is polled with a bounded timeout (``tests.slow_app.wait_until``).
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

import api.pool_slot as pool_slot
from api.app import create_app
from api.pool import SolverPool
from api.settings import Settings
from api.tasks import task_name
from planner.errors import InputCrashedSolver, RequestDeadlineExceeded, WorkerUnavailable
from planner.kinds import Kind
from planner.min_time.schema import parse_min_time
from tests.api.conftest import wait_until_warm
from tests.pool_faults import TEST_TASKS
from tests.seeds import SEED_003
from tests.slow_app import LATE_S, wait_until

POOL_SIZE = 2
DEADLINE_S = 8.0
"""The pool's deadline: above a replacement's warm-up on a loaded 2-core machine (1.5-4 s measured), so only ``hang`` meets it."""
ROOMY_DEADLINE_S = 30.0
"""The deadline of the check that a (fresh) worker serves: its first solve loads the compiled kernels (1-3 s loaded)."""
SEED_003_UNIFORM_S = 2.4028


def at_full_strength(pool: SolverPool) -> bool:
    status = pool.status()
    return status["alive"] == pool.size and len(pool.pids()) == pool.size


def assert_serves_seed_003(pool: SolverPool) -> None:
    answer = json.loads(pool.run(task_name(Kind.MIN_TIME), parse_min_time({**SEED_003, "methods": ["uniform_scaling"]}), deadline_s=ROOMY_DEADLINE_S))
    assert answer["methods"]["uniform_scaling"]["duration"] == pytest.approx(SEED_003_UNIFORM_S, abs=1e-4)


@pytest.fixture(scope="module")
def pool():
    solver_pool = SolverPool(POOL_SIZE, deadline_s=DEADLINE_S, tasks=TEST_TASKS)
    solver_pool.start()
    yield solver_pool
    solver_pool.close()
    assert solver_pool.pids() == []


WORKER_FAULTS = [
    # kind, expected error (None: an answer), the words it says, whether the worker is replaced
    ("raise", RuntimeError, "injected failure", False),
    ("unpicklable", RuntimeError, "cannot send the result", False),
    ("memory", WorkerUnavailable, "ran out of memory", True),
    ("base", WorkerUnavailable, "KeyboardInterrupt", True),
    ("exit", InputCrashedSolver, "made the solver process die (exit code 3) on two fresh solver workers", True),  # retried once, then 422
    ("hang", RequestDeadlineExceeded, f"ran past the request deadline of {DEADLINE_S:g} s", True),
    ("garbage", WorkerUnavailable, "could not be received (UnpicklingError)", True),
    ("extra_reply", None, "first answer", True),
]


@pytest.mark.parametrize(("kind", "error", "words", "replaced"), WORKER_FAULTS, ids=[f[0] for f in WORKER_FAULTS])
def test_a_fault_inside_the_worker_leaves_the_pool_at_full_strength(pool, kind, error, words, replaced):
    assert wait_until(lambda: at_full_strength(pool))
    before = set(pool.pids())
    started = time.monotonic()
    if error is None:
        assert pool.run("misbehave", kind) == words
    else:
        with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)")):
            pool.run("misbehave", kind)
    elapsed = time.monotonic() - started
    if kind == "hang":  # ended by the deadline: the worker was killed there
        assert DEADLINE_S <= elapsed < DEADLINE_S + LATE_S, elapsed
    else:  # answered by the fault itself, before the deadline
        assert elapsed < DEADLINE_S, elapsed
    assert wait_until(lambda: at_full_strength(pool) and bool(set(pool.pids()) - before) == replaced), (kind, before, pool.pids())
    assert_serves_seed_003(pool)
    assert at_full_strength(pool)


class FaultyConnection:
    """A worker's connection whose ``method`` raises ``error`` (every other attribute is the real one's).

    ``poll`` fails only when it waits (the exchange's wait for an answer), not for the idle check's poll(0)."""

    def __init__(self, real, method: str, error: BaseException) -> None:
        self.real, self.method, self.error = real, method, error

    def __getattr__(self, name):
        real = getattr(self.real, name)
        if name != self.method:
            return real

        def fail(*args, **kwargs):
            if name == "poll" and not (args and args[0] > 0):
                return real(*args, **kwargs)
            raise self.error

        return fail


SERVER_SIDE_FAULTS = [
    ("recv", MemoryError(), "answer could not be received (MemoryError)"),  # the 16 x 100k-knot case
    ("recv", KeyboardInterrupt(), "answer could not be received (KeyboardInterrupt)"),
    ("recv", EOFError(), "stopped unexpectedly"),
    ("send_bytes", RuntimeError("half a message"), "could not be sent to the solver worker (RuntimeError)"),
    ("poll", OSError("bad file descriptor"), "the solver worker failed (OSError)"),
]


@pytest.mark.parametrize(("method", "fault", "words"), SERVER_SIDE_FAULTS, ids=[f"{m}-{type(e).__name__}" for m, e, _ in SERVER_SIDE_FAULTS])
def test_a_fault_on_the_servers_end_of_the_pipe_replaces_the_worker(pool, method, fault, words):
    assert wait_until(lambda: at_full_strength(pool))
    before = set(pool.pids())
    for slot in pool._slots:  # whichever slot takes the job meets the fault
        slot.worker.connection = FaultyConnection(slot.worker.connection, method, fault)
    with pytest.raises(WorkerUnavailable, match=words.replace("(", r"\(").replace(")", r"\)")):
        pool.run("sleep", 0.0)
    for slot in pool._slots:  # undo the fault on any worker that was not replaced
        if slot.worker is not None and isinstance(slot.worker.connection, FaultyConnection):
            slot.worker.connection = slot.worker.connection.real
    assert wait_until(lambda: at_full_strength(pool) and len(set(pool.pids()) - before) >= 1)
    assert_serves_seed_003(pool)


def test_an_unpicklable_task_is_refused_and_the_worker_kept(pool):
    assert wait_until(lambda: at_full_strength(pool))
    before = pool.pids()
    with pytest.raises(RuntimeError, match="cannot send the task to a solver worker"):
        pool.run("sleep", lambda: 0)  # a lambda cannot be pickled: nothing reaches the worker
    assert pool.pids() == before
    assert_serves_seed_003(pool)


def test_a_dead_idle_worker_is_replaced_before_the_next_request(pool):
    import os
    import signal

    assert wait_until(lambda: at_full_strength(pool))
    victims = pool.pids()
    for pid in victims:
        os.kill(pid, signal.SIGKILL)
    # no request: the idle slots notice and replace their workers by themselves
    assert wait_until(lambda: at_full_strength(pool) and not set(pool.pids()) & set(victims))
    assert_serves_seed_003(pool)


def test_healthz_reports_a_degraded_pool_and_its_recovery(monkeypatch):
    """A replacement that cannot start (no file descriptors) makes /healthz 503 degraded; once processes start again the
    slot's next retry heals it. Retries are every 0.2 s here (the back-off would wait up to 10 s), so the recovery is
    polled, bounded, and never races a long back-off; the final min-time on the fresh worker has a roomy deadline."""
    monkeypatch.setattr(pool_slot, "RESPAWN_BACKOFF_S", (0.2,))
    settings = Settings(solver_workers=1, request_deadline_s=ROOMY_DEADLINE_S)
    with TestClient(create_app(settings), raise_server_exceptions=False) as client:
        wait_until_warm(client)
        healthy = client.get("/healthz")
        assert healthy.status_code == 200
        assert healthy.json() == {
            "status": "ok",
            "solver_workers": {"size": 1, "alive": 1, "busy": 0, "warming": 0, "down": 0, "queued": 0, "queue_size": 8},
        }
        pool = client.app.state.solver_pool

        real_worker = pool_slot.WorkerProcess

        def no_more_processes(*args, **kwargs):  # WorkerProcess(context, tasks, niceness)
            raise OSError(24, "Too many open files")

        monkeypatch.setattr(pool_slot, "WorkerProcess", no_more_processes)
        (victim,) = pool.pids()
        import os
        import signal

        os.kill(victim, signal.SIGKILL)
        assert wait_until(lambda: pool.status()["down"] == 1)
        degraded = client.get("/healthz")
        assert degraded.status_code == 503
        assert degraded.json()["status"] == "degraded"
        assert degraded.json()["solver_workers"]["alive"] == 0 and degraded.json()["solver_workers"]["size"] == 1

        monkeypatch.setattr(pool_slot, "WorkerProcess", real_worker)  # processes can be started again: the slot retries
        assert wait_until(lambda: client.get("/healthz").status_code == 200)
        answer = client.post("/v1/min-time", json={**SEED_003, "methods": ["uniform_scaling"]})
        assert answer.status_code == 200, answer.text
        assert answer.json()["methods"]["uniform_scaling"]["duration"] == pytest.approx(SEED_003_UNIFORM_S, abs=1e-4)


def test_the_plan_task_answers_a_robot_problem_with_its_task_space_and_a_plain_one_without(pool):
    """The plan task (api.tasks.plan) writes a problem with a robot through planner.task.forward.plan_response: its
    ``task_space`` is the RP robot's closed form p = q2 (cos q1, sin q1) at the samples; a problem without one has none."""
    from tests.api.test_plan_robot import RP_LINE

    answer = json.loads(pool.run(task_name(Kind.PLAN), RP_LINE, deadline_s=ROOMY_DEADLINE_S))
    q = np.array(answer["samples"]["position"])
    expected = np.column_stack([q[:, 1] * np.cos(q[:, 0]), q[:, 1] * np.sin(q[:, 0]), np.zeros(len(q))])
    assert np.allclose(answer["task_space"]["position"], expected, atol=1e-12)
    assert answer["task_space"]["singularity"]["time"] == pytest.approx(1.5, abs=1e-6)  # q2 = 0 halfway
    plain = json.loads(pool.run(task_name(Kind.PLAN), {k: v for k, v in RP_LINE.items() if k != "robot"}, deadline_s=ROOMY_DEADLINE_S))
    assert "task_space" not in plain and plain["samples"]["position"] == answer["samples"]["position"]
