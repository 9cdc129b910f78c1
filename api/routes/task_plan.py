"""POST /v1/task-plan: a Cartesian path for a robot -> the joint motion and its report (``planner.task_plan``);
POST /v1/task-plan/plot: its figure (PNG or SVG)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

import orjson
from fastapi import APIRouter, Body, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from api.deps import WorkerRunDep
from api.errors import error_response_doc
from api.responses import CSV_MEDIA_TYPE, FormatName, requested_format
from api.schemas import ErrorResponse
from api.tasks import task_name
from planner.formats import DEFAULT_FORMAT, FORMATS
from planner.kinds import Kind
from planner.task.schema import TaskPlanRequest

router = APIRouter(prefix="/v1", tags=[str(Kind.TASK_PLAN)])

_PHI = math.atan2(4, 3) - math.pi / 2  # seed 002: phi = alpha - 36.87 deg
TASK_PLAN_EXAMPLES = {
    "seed_002_rpr_line": {
        "summary": "Seed 002 Ex. 3 (d, e): RPR robot, a line with a state-to-rest quintic timing law",
        "description": "At t = 1 s: q = (1.3641 rad, 2.4943 m, -2.0239 rad), q' = (-1.7125 rad/s, -2.0145 m/s, 2.8415 rad/s).",
        "value": {
            "robot": "rpr-planar",
            "task_space": "planar",
            "path": {"type": "line", "start": [5.2, 1.5, math.radians(-60) + _PHI], "goal": [2.2, -2.5, math.radians(30) + _PHI]},
            "timing": {"duration": 2, "start_speed": {"linear": 2.5, "angular": math.radians(45)}},
            "initial_configuration": [2.0, 5.9, -3.7],
            "samples": 21,
        },
    },
    "seed_004_pr_joint_spline": {
        "summary": "Seed 004 Ex. 4: PR robot, start / via / goal converted by IK, then a joint cubic spline",
        "value": {
            "robot": "pr-planar",
            "task_space": "position",
            "path": {"type": "waypoints", "times": [0, 2, 4], "poses": [[0, 1, 0], [1.5, 0.25, 0], [3, 1, 0]]},
            "mapping": "joint_spline",
            "samples": 21,
        },
    },
}

TaskPlanBody = Annotated[TaskPlanRequest, Body(openapi_examples=TASK_PLAN_EXAMPLES)]
ERRORS = {
    413: {"model": ErrorResponse, "description": "Request body over the size cap (PLANNER_MAX_BODY_BYTES)."},
    422: error_response_doc(
        422,
        "A field breaks a rule, the robot is unknown, or a pose is unreachable (the error names its time, pose and residual).",
    ),
    503: error_response_doc(503, "The request ran past its deadline (the solver worker was stopped), or the queue is full."),
}


@router.post(
    "/task-plan",
    summary="Plan a Cartesian (task-space) path for a robot",
    response_model=None,
    responses={
        200: {
            "content": {"application/json": {}, CSV_MEDIA_TYPE: {"schema": {"type": "string"}}},
            "description": "The joint motion and its report; with format=csv (or Accept: text/csv) the joint samples as CSV.",
        },
        **ERRORS,
    },
)
async def task_plan(
    body: TaskPlanBody,
    run_in_worker: WorkerRunDep,
    request: Request,
    format: Annotated[
        FormatName | None,
        Query(description="csv: the joint samples as text/csv (as `Accept: text/csv`), joints named by the robot; json: the JSON response."),
    ] = None,
) -> Response:
    """A path for the robot's tip (`line` or `waypoints`) in a task space (`planar`, `position`, `pose`), timed by a
    timing law s(t), mapped to the joints `pointwise` (inverse kinematics at every sample) or by a `joint_spline`
    through the IK configurations. The answer: joint and task samples, the worst task error by forward kinematics,
    sigma_min(J) and `singular` events, branch switches, peaks, `limits_check` and the uniform time scaling.
    With `?format=csv` or `Accept: text/csv` the answer is the joint samples only, as POST /v1/plan's CSV:
    `time [s]`, then position, velocity and acceleration per joint, named by the robot's joints."""
    data = await run_in_worker(task_name(Kind.TASK_PLAN), body)  # JSON bytes
    chosen = requested_format(format, request.headers.get("accept"))
    if chosen != DEFAULT_FORMAT:  # a samples-only format (csv) of the joint samples
        return await run_in_threadpool(_table_response, chosen, data)
    return Response(data, media_type="application/json")


def _table_response(name: str, data: bytes) -> Response:
    """The joint samples of a task plan's JSON answer in format ``name`` (planner.formats.FORMATS: csv), joints named by the robot."""
    answer, output = orjson.loads(data), FORMATS[name]
    return Response(output.encode(answer, answer["robot"]["joint_names"]), media_type=output.media_type)


@router.post(
    "/task-plan/plot",
    summary="Plot a task plan: the path with the robot, the joints and sigma_min(J)",
    response_class=Response,
    responses={200: {"content": {"image/png": {}, "image/svg+xml": {}}, "description": "The figure."}, **ERRORS},
)
async def task_plan_plot(
    body: TaskPlanBody, run_in_worker: WorkerRunDep, format: Annotated[Literal["png", "svg"], Query(description="Image format.")] = "png"
) -> Response:
    """The tip's path (target and achieved) with the robot drawn at a few instants (in the plane for planar robots),
    joint position, velocity and acceleration against time, and sigma_min(J) with its threshold."""
    data = await run_in_worker(task_name(Kind.PLOT, of=Kind.TASK_PLAN), body, format)
    return Response(content=data, media_type="image/svg+xml" if format == "svg" else "image/png")
