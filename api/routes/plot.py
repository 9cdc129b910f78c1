"""POST /v1/plot: a plan body -> its figure (PNG, or SVG with ?format=svg); ?kind=min-time overlays the methods.

The body is a /v1/plan body (kind=plan) or a /v1/min-time body (kind=min-time): which one depends on a
query parameter, which a request-body schema cannot express. So the route takes the JSON object and
validates it with the library's model of its kind (``parse_problem`` / ``parse_min_time``: the same rules
and messages as those endpoints), and the OpenAPI document declares the body as *either* discriminated
union (``anyOf`` of the two, each ``oneOf`` on ``method``), referring to the same component schemas as
/v1/plan and /v1/min-time: /docs shows every field, and ``{}`` is invalid there as it is here (422).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Query
from fastapi.responses import Response
from pydantic import TypeAdapter
from starlette.concurrency import run_in_threadpool

from api.deps import WorkerRunDep
from api.errors import error_response_doc
from api.schemas import PLAN_EXAMPLES, SEED_QUINTIC, SEED_SPLINE, ErrorResponse
from api.tasks import PLOTTED_KINDS, task_name
from planner.families import PlanProblem
from planner.kinds import KINDS, Kind
from planner.min_time.schema import MinTimeRequest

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

PlottedKind = Literal[tuple(str(kind) for kind in PLOTTED_KINDS)]
"""``?kind=``: the kind of the body, one of ``api.tasks.PLOTTED_KINDS`` (plan, min-time)."""
PLOT_BODY_DESCRIPTION = "kind=plan: a /v1/plan body. kind=min-time: a /v1/min-time body (limits required; samples are chosen by the plot)."
PlotBody = Annotated[dict[str, Any], Body(description=PLOT_BODY_DESCRIPTION, openapi_examples=PLOT_EXAMPLES)]
"""Parsed as a JSON object here; validated by kind in the route (see the module's docstring)."""


def body_schema(model: Any, title: str) -> dict:
    """The JSON schema of a request union, its models referred to as OpenAPI components (defined by /v1/plan and /v1/min-time)."""
    schema = TypeAdapter(model).json_schema(ref_template="#/components/schemas/{model}")
    schema.pop("$defs", None)
    return {**schema, "title": title}


PLOT_BODY_SCHEMA = {
    "anyOf": [body_schema(PlanProblem, "Plan body (kind=plan)"), body_schema(MinTimeRequest, "Min-time body (kind=min-time)")],
    "title": "Plot body",
    "description": PLOT_BODY_DESCRIPTION,
}


@router.post(
    "/plot",
    summary="Plot a trajectory (PNG or SVG)",
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "The figure."},
        413: {"model": ErrorResponse, "description": "Request body over the size cap (PLANNER_MAX_BODY_BYTES)."},
        422: error_response_doc(422, "The body breaks a rule of its endpoint, or an option is unknown."),
        503: error_response_doc(
            503,
            "The request ran past its deadline (the plotting worker was stopped), or the plotting queue is full.",
        ),
    },
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {"schema": PLOT_BODY_SCHEMA}}}},
)
async def plot(
    body: PlotBody,
    run_in_worker: WorkerRunDep,
    format: Annotated[Literal["png", "svg"], Query(description="Image format.")] = "png",
    kind: Annotated[PlottedKind, Query(description="plan: position/velocity/acceleration; min-time: the methods' profiles.")] = str(Kind.PLAN),
    jerk: Annotated[bool, Query(description="kind=plan: add a jerk panel.")] = False,
) -> Response:
    """Position, velocity and acceleration (jerk on request) per joint, knots marked, limits dashed, exact peaks labelled;
    with `time_scaling` the planned and the uniformly scaled motion overlaid. `kind=min-time` overlays the velocity
    (and, up to 3 joints, acceleration) profiles of the min-time methods."""
    # validated here first (in a thread: a large body takes a while): a bad body gets its 422 without the process hop
    await run_in_threadpool(KINDS[Kind(kind)].parser(), body)
    data = await run_in_worker(task_name(Kind.PLOT), Kind(kind), body, format, jerk)  # matplotlib loads in the worker only
    return Response(content=data, media_type=MEDIA_TYPES[format])
