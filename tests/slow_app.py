"""Requests that are slow by construction, for the tests of the deadline machinery (issue 23, item 10).

A test that needs a request past its deadline must not rely on a body being heavy enough on this machine today (a
"heavy" min-time finished inside a 1 s deadline on a quiet machine, and an hour later took 4 s on a loaded one). It
sends ``POST /test-only/sleep`` instead: a route added to a real app that runs the solver pool's ``sleep`` task
(``tests.pool_faults.sleep``, added to the app's task table here: never shipped) through the same dependency as the real routes
(``api.deps.WorkerRun``: deadline from arrival, bounded queue, cancelled on disconnect, the pool's 503s mapped by
``api.errors``). Asked for ``SLEEP_PAST_ANY_DEADLINE_S``, it holds a worker far past every deadline the tests set.

``wait_until(condition, timeout_s)``: polling with a bounded timeout, instead of a fixed sleep.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

from fastapi import APIRouter, FastAPI, Query

from api.app import create_app, new_pool
from api.deps import WorkerRunDep
from api.pool import EXPIRY_GRACE_S
from api.settings import Settings
from api.tasks import TASKS
from tests.pool_faults import FAULT_TASKS

SLEEP_ROUTE = "/test-only/sleep"
SLEEP_PAST_ANY_DEADLINE_S = 600.0
"""How long the sleeping task is asked to take [s]: 30x the longest deadline these tests set (20 s), and longer
than any test runs, so it never answers by itself."""
LOADED_MACHINE_S = 60.0
"""Bound of a wait for something that takes ~0.1-1 s on a quiet machine (a worker's warm-up, a replacement, a
cold first solve) when the machine is loaded [s]: generous, since a passing test never waits it out."""

LATE_S = EXPIRY_GRACE_S + 3.0
"""How late past its deadline a 503 may come on a loaded machine [s]: the pool's grace for the kill, plus scheduling."""

router = APIRouter()


@router.post(SLEEP_ROUTE, include_in_schema=False)
async def sleep_in_a_worker(run_in_worker: WorkerRunDep, seconds: float = Query(SLEEP_PAST_ANY_DEADLINE_S, ge=0)) -> dict:
    """TEST ONLY: hold a solver worker for ``seconds`` [s] (the ``sleep`` task), then answer ``{"slept_s": seconds}``."""
    return {"slept_s": await run_in_worker("sleep", seconds)}


def with_sleep_route(app: FastAPI, tasks: Mapping | None = None) -> FastAPI:
    """``app`` with ``POST /test-only/sleep?seconds=S`` added (it keeps the app's own dependencies, e.g. the warm-up wait), its
    solver pools running the fault tasks (``tests.pool_faults.FAULT_TASKS``) and ``tasks`` besides (or instead of) its own.

    Call it before the app serves: its pool, not started yet, is replaced by one with the new table."""
    app.state.solver_tasks = {**(app.state.solver_tasks or TASKS), **FAULT_TASKS, **(tasks or {})}
    app.state.solver_pool.close()
    app.state.solver_pool = new_pool(app.state.settings, app.state.solver_tasks)
    app.include_router(router)
    return app


def create_slow_app(settings: Settings) -> FastAPI:
    """``api.app.create_app(settings)`` plus the sleeping route."""
    return with_sleep_route(create_app(settings))


def wait_until(condition: Callable[[], bool], timeout_s: float = LOADED_MACHINE_S, every_s: float = 0.02) -> bool:
    """Poll ``condition`` until it is true (True) or ``timeout_s`` [s] has passed (its last value)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(every_s)
    return condition()
