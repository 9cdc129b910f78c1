"""POST /v1/plot: a plan body -> its figure (PNG, or SVG with ?format=svg); ?kind=min-time overlays the methods."""
from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query, Request
from fastapi.responses import Response

from api.schemas import PLAN_EXAMPLES, SEED_QUINTIC, SEED_SPLINE, ErrorResponse
from planner.min_time.schema import parse_min_time
from planner.plan import parse_problem

router = APIRouter(prefix="/v1", tags=["plot"])

MEDIA_TYPES = {"png": "image/png", "svg": "image/svg+xml"}
PLOT_EXAMPLES = {
    **{k: v for k, v in PLAN_EXAMPLES.items() if k != "ros_profile"},
    "seed_001_scaled_overlay": {
        "summary": "Seed 001 spline with time scaling applied: original and scaled motion overlaid",
        "value": {**SEED_SPLINE, "time_scaling": "apply"},
    },
    "seed_003_min_time": {"summary": "Seed 003 quintic, for ?kind=min-time", "value": SEED_QUINTIC},
}

PlotBody = Annotated[
    dict[str, Any],
    Body(
        description="kind=plan: a /v1/plan body. kind=min-time: a /v1/min-time body (limits required; samples are chosen by the plot).",
        openapi_examples=PLOT_EXAMPLES,
    ),
]


@router.post(
    "/plot",
    summary="Plot a trajectory (PNG or SVG)",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "The figure."},
        422: {"model": ErrorResponse, "description": "The body breaks a rule of its endpoint, or an option is unknown."},
        503: {"model": ErrorResponse, "description": "The request ran past its deadline (the plotting worker was stopped)."},
    },
)
def plot(
    request: Request,
    body: PlotBody,
    format: Annotated[Literal["png", "svg"], Query(description="Image format.")] = "png",
    kind: Annotated[Literal["plan", "min-time"], Query(description="plan: position/velocity/acceleration; min-time: the methods' profiles.")] = "plan",
    jerk: Annotated[bool, Query(description="kind=plan: add a jerk panel.")] = False,
) -> Response:
    """Position, velocity and acceleration (jerk on request) per joint, knots marked, limits dashed, exact peaks labelled;
    with `time_scaling` the planned and the uniformly scaled motion overlaid. `kind=min-time` overlays the velocity
    (and, up to 3 joints, acceleration) profiles of the min-time methods."""
    # validated here first: a bad body gets its 422 without the process hop (and is never pickled)
    parse_min_time(body) if kind == "min-time" else parse_problem(body)
    data = request.app.state.solver_pool.run("plot", kind, body, format, jerk)  # matplotlib loads in the worker only
    return Response(content=data, media_type=MEDIA_TYPES[format])
