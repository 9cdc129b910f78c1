"""The ASGI application ``app``: offline docs, the routers of ``api.routes``, one error mapping.

Run it with ``planner serve`` (``api.cli``: uvicorn on ``api.app:app``). ``create_app(settings)`` builds another
instance, e.g. with a smaller body cap in tests. The app keeps its settings and solver pool in ``app.state``; the
routes receive them through ``api.deps`` (``Depends``), so a test replaces either with ``app.dependency_overrides``.

How a route reads the registries: it validates with the library's models (``planner.families.FAMILIES``,
``planner.min_time`` methods) and names its kind from ``planner.kinds.KINDS``; what runs in a solver worker is
named by ``api.tasks.task_name(kind)``, a key of the pool's task table. No route spells a family's or method's
name: its examples come from ``api.schemas`` (worked problems of ``problems/``).
"""

from __future__ import annotations

import asyncio
import logging
import time
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi_offline import FastAPIOffline
from starlette.concurrency import run_in_threadpool

import planner
from api.deps import wait_until_warm
from api.errors import install_error_handlers
from api.pool import ARRIVAL_KEY, SolverPool
from api.routes import ROUTERS
from api.settings import SETTINGS, Settings
from api.worker_process import TaskTable
from planner.robots import urdf_builds_deferred

logger = logging.getLogger("api")


def families_table() -> str:
    """The problem families (``method``) as a Markdown table, from the registry (planner.families.FAMILIES)."""
    rows = [f"| `{f.name}` | {f.summary} | {f.example} |" for f in planner.FAMILIES.values()]
    return "\n".join(["| `method` | what it is | worked example |", "|---|---|---|", *rows])


DESCRIPTION = f"""\
Trajectory planning for robot joints and tool paths: the same JSON as the Python calls `planner.plan(body)` and `planner.task_plan(body)`.

{families_table()}

Units are the caller's, used consistently (the worked examples use degrees and seconds). A joint-valued
field is a number for one joint or a list of one value per joint. Errors: 422 with a `detail` list naming
the field and the rule, 413 for a body over the cap, 503 when a solver runs out of time or the request runs
past its deadline.

Min-time, plots, `enforce_limits` QPs and large plans run in solver worker processes under a hard
per-request deadline, counted from the request's arrival: past it the worker is killed and the answer is
503 with the reason. They wait for a busy worker in a bounded queue; when it is full the answer is an
immediate 503 with `Retry-After`. A client that disconnects cancels its computation.
"""


def _shown(value) -> str:
    """A cap as the docs table shows it: floats short (1e+09, not 1000000000.0), integers exact, never wrapped
    and padded from the next column (Swagger UI pads no table cell)."""
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f'<span style="white-space: nowrap">{text}</span>&nbsp;&nbsp;'


def _env_name(env: str) -> str:
    """An environment variable's name as code that may wrap only after an underscore (redoc breaks code anywhere)."""
    pieces = env.replace("_", "_\n").split("\n")
    return "<code>" + "<wbr>".join(f'<span style="white-space: nowrap">{p}</span>' for p in pieces) + "</code>"


def limits_table(settings: Settings) -> str:
    """The caps in force as a Markdown table (shown in the OpenAPI description; also ``GET /v1/limits``)."""
    rows = [f"| {_env_name(row['env'])} | {_shown(row['value'])} | {row['description']} |" for row in settings.limits()]
    return "\n".join(
        [
            "Limits in force (each set by its environment variable; `GET /v1/limits` lists them as JSON):",
            "",
            "| variable | value | meaning |",
            "|---|---|---|",
            *rows,
        ]
    )


def new_pool(settings: Settings, tasks: TaskTable | None = None) -> SolverPool:
    """A solver pool as ``settings`` configure it, running ``tasks`` (default ``api.tasks.TASKS``); not started."""
    return SolverPool(
        settings.solver_workers,
        settings.request_deadline_s,
        settings.solver_worker_max_tasks,
        queue_size=settings.solver_queue_size,
        niceness=settings.solver_worker_nice,
        tasks=tasks,
    )


class ArrivalTime:
    """Pure-ASGI middleware: stamps ``scope[ARRIVAL_KEY] = time.monotonic()`` as a request enters the app,
    so a worker-bound request's deadline counts from its arrival (body upload and queueing included)."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "http":
            scope.setdefault(ARRIVAL_KEY, time.monotonic())
        await self.app(scope, receive, send)


class DeferredURDFBuilds:
    """Pure-ASGI middleware: every request runs in ``planner.robots.urdf_builds_deferred()``, so a URDF robot in a body is
    validated for its shape and size only here and built (parsed by Pinocchio) in a solver worker, never in the server process."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        with urdf_builds_deferred():
            await self.app(scope, receive, send)


async def warm_up_service(app: FastAPI, pool: SolverPool, warm: asyncio.Event) -> None:
    """The start-up warm-up, in threads: the compiled kernels and QP plugins (``planner.warm_up``), then the solver
    pool's workers; then ``app.state.ready`` (``/healthz`` 200). ``warm`` is set either way: the POSTs held for it go on."""
    try:
        await run_in_threadpool(planner.warm_up)
        await run_in_threadpool(pool.start)
        app.state.ready = True
    except Exception:
        app.state.warm_up_failed = True
        logger.exception("the start-up warm-up failed: /healthz answers 503 degraded; requests are served, compiling on first use")
    finally:
        warm.set()


def create_app(settings: Settings = SETTINGS, tasks: TaskTable | None = None) -> FastAPI:
    """A configured application: lifespan warm-up, routers, error handlers, body cap; its solver pools run ``tasks``
    (``app.state.solver_tasks``; None: ``api.tasks.TASKS``).

    The warm-up runs in the background of the lifespan, so the server binds and answers at once: ``/healthz`` says
    503 ``starting`` until it is done, GETs are served, and POSTs wait for it (``api.deps.wait_until_warm``)."""

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from api.serving import limit_repeated_logs

        limit_repeated_logs()  # here: in every server process, after uvicorn has configured logging
        for note in settings.effective_caps()[1]:
            logger.info("%s", note)
        app.state.ready = app.state.warm_up_failed = False
        pool = app.state.solver_pool
        warming = None
        if settings.warm_up:
            app.state.warm = asyncio.Event()
            warming = asyncio.create_task(warm_up_service(app, pool, app.state.warm))
        else:
            app.state.ready = True
        try:
            yield
        finally:
            app.state.ready = False
            if warming is not None:
                await warming  # its threads cannot be stopped; the pool closes after its start
            app.state.warm = None
            app.state.solver_pool = new_pool(settings, app.state.solver_tasks)  # a later lifespan (another TestClient) starts afresh
            await run_in_threadpool(pool.close)

    app = FastAPIOffline(
        title=settings.title,
        version="1",
        description=DESCRIPTION + "\n" + limits_table(settings),
        lifespan=lifespan,
        max_body_size=settings.max_body_bytes,
        debug=False,
        dependencies=[Depends(wait_until_warm)],
    )
    app.state.settings = settings
    app.state.ready = app.state.warm_up_failed = False
    app.state.warm = None  # an asyncio.Event while a lifespan's warm-up runs
    app.state.solver_tasks = tasks
    app.state.solver_pool = new_pool(settings, tasks)  # starts its workers on first use if no lifespan runs
    if settings.cors_origin_list:
        app.add_middleware(CORSMiddleware, allow_origins=settings.cors_origin_list, allow_methods=["GET", "POST"], allow_headers=["content-type"])
    app.add_middleware(DeferredURDFBuilds)
    app.add_middleware(ArrivalTime)  # added last: the outermost of the app's own middleware
    for router in ROUTERS:
        app.include_router(router)
    install_error_handlers(app)
    return app


app = create_app()
