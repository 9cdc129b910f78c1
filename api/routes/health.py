"""GET /healthz: readiness. 200 once the solvers are warm and every solver worker is up (or being replaced), else 503.

The server answers from its first moment: the warm-up (compiled kernels, solver plugins, solver workers) runs in the
background, and /healthz says 503 ``starting`` until it is done (``api.app.warm_up_service``)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from api.deps import PoolDep

router = APIRouter(tags=["service"])


class SolverWorkers(BaseModel):
    size: int = Field(description="Solver worker processes configured (PLANNER_SOLVER_WORKERS).")
    alive: int = Field(description="Warm and serving (idle or busy).")
    busy: int = Field(description="Running a request now.")
    warming: int = Field(description="A replacement starting (after a kill at the deadline, a crash or a retirement).")
    down: int = Field(description="A replacement failed to start; retried with back-off.")
    queued: int = Field(description="Requests waiting for a worker.")
    queue_size: int = Field(description="Most requests that may wait (PLANNER_SOLVER_QUEUE_SIZE); past it, 503 at once.")


class Health(BaseModel):
    status: Literal["ok", "starting", "degraded"] = Field(
        description="ok: ready; starting: the warm-up (compiled kernels, solver plugins, solver workers) is still running; "
        "degraded: solver workers are missing and could not be replaced, or the warm-up failed (logged)."
    )
    solver_workers: SolverWorkers | None = Field(None, description="The solver pool's strength (absent while starting).")


@router.get(
    "/healthz",
    response_model=Health,
    response_model_exclude_none=True,
    summary="Readiness: the solvers are loaded and the solver pool is at strength",
    responses={503: {"model": Health, "description": "Starting (solvers not warm yet), or degraded (solver workers missing)."}},
)
async def healthz(request: Request, pool: PoolDep):
    if getattr(request.app.state, "warm_up_failed", False):
        return JSONResponse(status_code=503, content={"status": "degraded"})
    if not getattr(request.app.state, "ready", False):
        return JSONResponse(status_code=503, content={"status": "starting"})
    strength = pool.status()
    workers = {key: strength[key] for key in SolverWorkers.model_fields}
    if strength["started"] and strength["down"] > 0:
        return JSONResponse(status_code=503, content={"status": "degraded", "solver_workers": workers})
    return {"status": "ok", "solver_workers": workers}
