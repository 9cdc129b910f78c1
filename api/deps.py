"""The routes' dependencies: the app's settings and solver pool (``app.state``, set by ``create_app``).

Routes declare them with ``Depends``, so a test swaps either with ``app.dependency_overrides[get_pool] = ...``
instead of patching the app. ``WorkerRun`` is a request's handle on the pool: a task run there gets the
request's deadline, counted from its arrival, and is cancelled when the client disconnects.
"""

from __future__ import annotations

import asyncio
import time
from typing import Annotated, Any

from fastapi import Depends, Request

from api.pool import ARRIVAL_KEY, SolverPool
from api.settings import Settings
from planner.errors import ServiceStarting


def get_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    return request.app.state.settings


def get_pool(request: Request) -> SolverPool:
    """The app's solver pool (a fresh one after each lifespan: read per request, never cached)."""
    return request.app.state.solver_pool


class WorkerRun:
    """``await run(task, *args)``: ``task`` of the pool's task table (``api.tasks.task_name``) on ``pool`` for ``request`` (deadline from arrival,
    bounded queue, cancelled on disconnect); raises the pool's 503 errors."""

    def __init__(self, request: Request, pool: SolverPool) -> None:
        self.request, self.pool = request, pool

    async def __call__(self, task: str, *args: Any) -> Any:
        return await self.pool.run_async(task, *args, arrival=self.request.scope.get(ARRIVAL_KEY), receive=self.request.receive)


def get_worker_run(request: Request, pool: Annotated[SolverPool, Depends(get_pool)]) -> WorkerRun:
    return WorkerRun(request, pool)


async def wait_until_warm(request: Request) -> None:
    """Every route's dependency: while the lifespan's warm-up runs (``app.state.warm``, an asyncio.Event), a POST waits
    for it, at most until its deadline (PLANNER_REQUEST_DEADLINE_S from arrival), then ServiceStarting (503, Retry-After).
    GETs (the page, docs, problems, robots, limits, /healthz) need no solver and never wait."""
    warm = getattr(request.app.state, "warm", None)
    if warm is None or warm.is_set() or request.method in ("GET", "HEAD"):
        return
    deadline_s = request.app.state.settings.request_deadline_s
    waited_s = time.monotonic() - request.scope.get(ARRIVAL_KEY, time.monotonic())
    try:
        await asyncio.wait_for(warm.wait(), max(0.0, deadline_s - waited_s))
    except TimeoutError:
        raise ServiceStarting(
            f"the service is still starting (compiling its kernels, starting its solver workers) after the request's deadline of "
            f"{deadline_s:g} s (PLANNER_REQUEST_DEADLINE_S); retry shortly: GET /healthz answers 200 once it is ready"
        ) from None


SettingsDep = Annotated[Settings, Depends(get_settings)]
PoolDep = Annotated[SolverPool, Depends(get_pool)]
WorkerRunDep = Annotated[WorkerRun, Depends(get_worker_run)]
