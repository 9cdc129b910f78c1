"""GET /healthz: 200 once the solvers are warm (the app's lifespan runs ``planner.warm_up()``), else 503."""
from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from api.schemas import Health

router = APIRouter(tags=["service"])


@router.get(
    "/healthz",
    response_model=Health,
    summary="Readiness: the solvers are loaded",
    responses={503: {"model": Health, "description": "Still starting (solvers not warm yet)."}},
)
async def healthz(request: Request):
    if not getattr(request.app.state, "ready", False):
        return JSONResponse(status_code=503, content={"status": "starting"})
    return {"status": "ok"}
