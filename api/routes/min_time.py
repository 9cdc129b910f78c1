"""POST /v1/min-time: a plan body with limits -> uniform scaling, TOPP-RA, Ruckig and optimized durations side by side."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from fastapi import APIRouter, Body, Query, Request, Response
from pydantic import BaseModel, Field

from api.deps import WorkerRunDep
from api.errors import error_response_doc
from api.responses import FormatName, NumpyJSONResponse, refuse_format, requested_format
from api.schemas import MIN_TIME_EXAMPLES, Binding, ErrorResponse
from api.tasks import task_name
from planner.families import FamilyName
from planner.formats import FORMATS
from planner.kinds import Kind, Status
from planner.min_time.schema import MIN_TIME_MODELS
from planner.task.min_time import TaskMinTimeRequest

router = APIRouter(prefix="/v1", tags=[str(Kind.MIN_TIME)])


class MethodResult(BaseModel):
    """One method's answer. ``ok`` means its profile, rebuilt exactly by the service, is within every given limit."""

    status: Literal[Status.OK.value, Status.FAILED.value, Status.NOT_APPLICABLE.value]
    duration: float | None = Field(None, description="Achieved (verified, certified) duration (s); present when status is ok.")
    solve_time_s: float
    same_path: bool = Field(description="Whether the method keeps the planned geometric path (uniform_scaling, toppra).")
    through_knots: bool = Field(description="Whether the motion passes through every planned knot.")
    message: str | None = Field(None, description="The reason, when status is not ok.")
    notes: list[str] | None = Field(None, description="What the method did beyond the plain answer (e.g. a certification by time scaling).")
    ratio_to_uniform: float | None = Field(None, description="duration / the uniform-scaling duration.")
    max_limit_ratio: float | None = Field(None, description="Worst |peak| / limit of the verified profile (exact peaks, checked by the service).")
    raw_duration: float | None = Field(None, description="toppra, ruckig: the peer's own duration before certification (s).")
    raw_max_limit_ratio: float | None = Field(None, description="toppra, ruckig: worst |peak| / limit of the peer's own profile (exact).")
    duration_ignoring_jerk: float | None = Field(
        None, description="toppra with a jerk limit (not_applicable): its certified duration under the velocity and acceleration limits alone (s)."
    )
    factor: float | None = Field(None, description="uniform_scaling: new duration / planned duration.")
    binding: Binding | None = Field(None, description="uniform_scaling: the joint, quantity and instant that set the factor.")
    gridpoints: int | None = Field(None, description="toppra: path grid intervals used.")
    mode: str | None = Field(None, description="ruckig: state_to_state or per_segment.")
    segment_durations: list[float] | None = Field(None, description="ruckig: duration of each ruckig segment (s).")
    breaks: list[float] | None = Field(None, description="optimized_durations: the new knot times.")
    iterations: int | None = Field(None, description="optimized_durations: IPOPT iterations (all solves), or re-planning rounds without the NLP.")
    solver: str | None = Field(None, description="optimized_durations: ipopt (the NLP), or nelder_mead / per_segment_scaling without it.")
    solver_status: str | None = Field(None, description="optimized_durations: IPOPT's return status of the last solve.")
    start_duration: float | None = Field(None, description="optimized_durations: the duration of its starting point, per-segment scaling (s).")
    binding_limits: list[dict[str, Any]] | None = Field(
        None, description="optimized_durations: where the limits bind: {segment, joint, quantity, time (s), ratio}, highest ratio first."
    )
    continuity: str | None = Field(None, description="optimized_durations: the answer's continuity at the interior knots, e.g. C2.")
    knot_velocities: list[list[float]] | None = Field(None, description="optimized_durations, free_knot_states: the knot velocities (N, dof).")
    knot_accelerations: list[list[float]] | None = Field(
        None, description="optimized_durations with free_knot_states, degree 5: the answer's knot accelerations (N, dof)."
    )
    samples: dict[str, Any] | None = Field(None, description="include_samples: time, position, velocity, acceleration.")


class Baseline(BaseModel):
    duration: float
    factor: float
    binding: Binding | None


class MinTimeResponse(BaseModel):
    """Exactly what ``planner.min_time.min_time(body)`` returns."""

    method: FamilyName
    dof: int
    start_time: float
    planned_duration: float
    baseline: Baseline | None = Field(description="Uniform scaling, always computed.")
    methods: dict[str, MethodResult] = Field(description="One entry per requested method, in the requested order.")
    fastest: str | None = Field(description="The shortest duration among the methods with status ok (it may leave the planned path).")
    fastest_same_path: str | None = Field(description="The shortest among the ok methods that keep the planned path (the along-path answer).")


AnyMinTimeRequest = Annotated[Union[(*MIN_TIME_MODELS.values(), TaskMinTimeRequest)], Field(discriminator="method")]  # noqa: UP007
"""A joint plan body of any family, or a task-plan body (``"method": "task_plan"``: minimum time along the task path)."""
MinTimeBody = Annotated[AnyMinTimeRequest, Body(openapi_examples=MIN_TIME_EXAMPLES)]


@router.post(
    "/min-time",
    summary="Minimum time, compared across four methods",
    response_class=NumpyJSONResponse,
    response_model=None,
    responses={
        200: {"model": MinTimeResponse, "description": "One entry per method; a failing method never fails the request."},
        413: {"model": ErrorResponse, "description": "Request body over the size cap (PLANNER_MAX_BODY_BYTES)."},
        422: error_response_doc(
            422,
            "A field breaks a rule (limits are required), or CSV was asked for (format=csv, Accept: text/csv).",
        ),
        503: error_response_doc(503, "The request ran past its deadline (the solver worker was stopped)."),
    },
)
async def min_time(
    body: MinTimeBody,
    run_in_worker: WorkerRunDep,
    request: Request,
    format: Annotated[
        FormatName | None,
        Query(description="json (the default). csv is refused with a 422: the comparison is not one table of samples."),
    ] = None,
) -> Response:
    """A plan body (any family) with `limits`; optional `methods`, per-method options and `include_samples`.

    `uniform_scaling` is the exact minimal uniform factor; `toppra` retimes the same path time-optimally;
    `ruckig` is jerk-limited time-optimal (state to state, or per segment through the knots); `optimized_durations`
    re-plans the same family with the segment durations minimized under the limits.
    A task-plan body (`"method": "task_plan"`) asks for the minimum time along its task path: uniform scaling of the
    timing law, and TOPP-RA on the joint path q(s) under the robot's joint limits (ruckig: not_applicable).
    """
    chosen = requested_format(format, request.headers.get("accept"))
    if FORMATS[chosen].samples_only:  # refused before any work, never answered as JSON instead
        refuse_format(
            chosen, format is not None, "POST /v1/min-time", "its methods' durations, ratios and profiles on their own instants are not one table"
        )
    if isinstance(body, TaskMinTimeRequest):  # along a task path: uniform scaling and TOPP-RA on q(s)
        return Response(await run_in_worker(task_name(Kind.MIN_TIME, of=Kind.TASK_PLAN), body), media_type="application/json")
    if body.robot_pending:  # a URDF robot: the body itself (parsed already), validated in full and its robot built in the worker
        return Response(await run_in_worker(task_name(Kind.MIN_TIME), await request.json()), media_type="application/json")
    return Response(await run_in_worker(task_name(Kind.MIN_TIME), body), media_type="application/json")  # JSON bytes
