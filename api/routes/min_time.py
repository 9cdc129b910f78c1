"""POST /v1/min-time: a plan body with limits -> uniform scaling, TOPP-RA, Ruckig and optimized durations side by side."""
from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Request, Response
from pydantic import BaseModel, Field

from api.responses import NumpyJSONResponse
from api.schemas import SEED_QUINTIC, SEED_SPLINE, Binding, ErrorResponse, MessageResponse
from planner.min_time.schema import MinTimeRequest

router = APIRouter(prefix="/v1", tags=["min-time"])

MIN_TIME_EXAMPLES = {
    "seed_001_cubic_spline": {
        "summary": "Seed 001 spline, V = 250, A = 1000",
        "description": "Uniform scaling 3.6973 s; TOPP-RA 2.2394 s at 1000 gridpoints (exact along-path optimum 2.2304 s); "
        "Ruckig per segment 2.139 s; optimized durations about 2.15 s.",
        "value": SEED_SPLINE,
    },
    "seed_003_quintic_two_joints": {
        "summary": "Seed 003 RP quintic, per-joint bounds",
        "description": "Uniform scaling 2.4028 s; straight joint-line optimum 2.0139 s (TOPP-RA); Ruckig state-to-state 2.0111 s.",
        "value": SEED_QUINTIC,
    },
    "seed_001_toppra_500_with_samples": {
        "summary": "Seed 001, TOPP-RA only at 500 gridpoints, with sampled profiles",
        "value": {**SEED_SPLINE, "methods": ["uniform_scaling", "toppra"], "toppra": {"gridpoints": 500}, "include_samples": True, "samples": 21},
    },
}


class MethodResult(BaseModel):
    status: Literal["ok", "failed", "not_applicable"]
    duration: float | None = Field(None, description="Achieved duration (s); present when status is ok.")
    solve_time_s: float
    message: str | None = Field(None, description="The reason, when status is not ok.")
    ratio_to_uniform: float | None = Field(None, description="duration / the uniform-scaling duration.")
    max_limit_ratio: float | None = Field(None, description="Worst |peak| / limit of the result, checked by the service.")
    gridpoints: int | None = Field(None, description="toppra: path grid intervals used.")
    mode: str | None = Field(None, description="ruckig: state_to_state or per_segment.")
    breaks: list[float] | None = Field(None, description="optimized_durations: the new knot times.")
    samples: dict[str, Any] | None = Field(None, description="include_samples: time, position, velocity, acceleration.")


class Baseline(BaseModel):
    duration: float
    factor: float
    binding: Binding | None


class MinTimeResponse(BaseModel):
    """Exactly what ``planner.min_time.min_time(body)`` returns."""

    method: Literal["four_three_four", "cubic_spline", "quintic", "via_points"]
    dof: int
    start_time: float
    planned_duration: float
    baseline: Baseline | None = Field(description="Uniform scaling, always computed.")
    methods: dict[str, MethodResult] = Field(description="One entry per requested method, in the requested order.")
    fastest: str | None


MinTimeBody = Annotated[MinTimeRequest, Body(openapi_examples=MIN_TIME_EXAMPLES)]


@router.post(
    "/min-time",
    summary="Minimum time, compared across four methods",
    response_class=NumpyJSONResponse,
    response_model=None,
    responses={
        200: {"model": MinTimeResponse, "description": "One entry per method; a failing method never fails the request."},
        413: {"model": MessageResponse, "description": "Request body over the size cap."},
        422: {"model": ErrorResponse, "description": "A field breaks a rule (limits are required)."},
        503: {"model": ErrorResponse, "description": "The request ran past its deadline (the solver worker was stopped)."},
    },
)
def min_time(body: MinTimeBody, request: Request) -> Response:
    """A plan body (any family) with `limits`; optional `methods`, per-method options and `include_samples`.

    `uniform_scaling` is the exact minimal uniform factor; `toppra` retimes the same path time-optimally;
    `ruckig` is jerk-limited time-optimal (state to state, or per segment through the knots); `optimized_durations`
    re-plans the same family with the segment durations minimized under the limits.
    """
    return Response(request.app.state.solver_pool.run("min_time", body), media_type="application/json")  # JSON bytes
