"""The ASGI application ``app``: offline docs, the routers of ``api.routes``, one error mapping.

Run it with ``planner serve`` (uvicorn on ``api.app:app``). ``create_app(settings)`` builds another instance,
e.g. with a smaller body cap in tests.
"""
from __future__ import annotations

from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline
from starlette.concurrency import run_in_threadpool

import planner
from api.errors import install_error_handlers
from api.routes import ROUTERS
from api.settings import SETTINGS, Settings

DESCRIPTION = """\
Joint-space trajectory planning, contract v1: the same JSON as the Python call `planner.plan(body)`.

Families (`method`): `four_three_four`, `cubic_spline`, `quintic`, `via_points`. Units are the caller's,
used consistently (the worked examples use degrees and seconds). A joint-valued field is a number for one
joint or a list of one value per joint. Errors: 422 with a `detail` list naming the field and the rule,
413 for a body over the cap, 503 when a solver runs out of time.
"""


def create_app(settings: Settings = SETTINGS) -> FastAPI:
    """A configured application: lifespan warm-up, routers, error handlers, body cap."""

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        app.state.ready = False
        if settings.warm_up:
            await run_in_threadpool(planner.warm_up)
        app.state.ready = True
        yield

    app = FastAPIOffline(
        title=settings.title,
        version="1",
        description=DESCRIPTION,
        lifespan=lifespan,
        max_body_size=settings.max_body_bytes,
    )
    app.state.settings = settings
    app.state.ready = False
    for router in ROUTERS:
        app.include_router(router)
    install_error_handlers(app)
    return app


app = create_app()
