"""POST /v1/plan: a plan body (contract v1) -> the trajectory, exactly as ``planner.plan(body)`` returns it."""

from __future__ import annotations

from typing import Annotated

import numpy as np
import orjson
from fastapi import APIRouter, Body, Query, Request, Response
from starlette.concurrency import run_in_threadpool

import planner
from api.deps import SettingsDep, WorkerRunDep
from api.errors import error_response_doc
from api.responses import CSV_MEDIA_TYPE, FormatName, NumpyJSONResponse, requested_format
from api.schemas import CSV_EXAMPLE, PLAN_EXAMPLES, SEED_FOUR_THREE_FOUR, ErrorResponse, PlanResponse
from api.settings import Settings
from api.tasks import task_name
from planner.families import PlanProblem
from planner.formats import DEFAULT_FORMAT, FORMATS, PROFILE_FORMATS
from planner.kinds import Kind
from planner.sampling import DEFAULT_SAMPLES

router = APIRouter(prefix="/v1", tags=["plan"])

EXAMPLE_RESPONSE = planner.plan({**SEED_FOUR_THREE_FOUR, "samples": 3})
"""The answer to seed 000 (3 samples), shown as the 200 example in the docs."""

PlanBody = Annotated[PlanProblem, Body(openapi_examples=PLAN_EXAMPLES)]
"""The library's request model (a union discriminated on ``method``), with the seed problems as examples."""


def runs_in_worker(problem, settings: Settings) -> bool:
    """True for the plans that could run long, or that carry untrusted model text: a URDF robot (always: its build was left
    pending here, ``Problem.robot_pending``), enforce_limits QPs, and sizes above the in-process thresholds, the robot's work
    counted too (a forward kinematics, Jacobian and SVD per sample instant: ``inprocess_max_robot_samples``)."""
    if problem.robot_pending or getattr(problem, "enforce_limits", False):
        return True
    knots, dof = problem.knot_positions.shape
    if knots * dof > settings.inprocess_max_knots_x_joints:
        return True
    if problem.sample_period is None:
        samples = problem.samples or DEFAULT_SAMPLES
    else:
        with np.errstate(over="ignore"):  # inf for a denormal period: the worker refuses it with the caps' message
            samples = (problem.knot_times[-1] - problem.knot_times[0]) / problem.sample_period + 2
    if problem.robot is not None and samples > settings.inprocess_max_robot_samples:
        return True
    return samples * dof > settings.inprocess_max_sample_values


@router.post(
    "/plan",
    summary="Plan a joint-space trajectory",
    response_class=NumpyJSONResponse,
    response_model=None,
    responses={
        200: {
            "model": PlanResponse,
            "description": "Coefficients, knots, exact peaks, limit check, time scaling, samples.",
            "content": {
                "application/json": {"example": EXAMPLE_RESPONSE},
                CSV_MEDIA_TYPE: {
                    "schema": {"type": "string"},
                    "example": CSV_EXAMPLE,
                },
            },
        },
        413: {"model": ErrorResponse, "description": "Request body over the size cap (PLANNER_MAX_BODY_BYTES)."},
        422: error_response_doc(422, "A field breaks a rule, the problem is infeasible, or the solver failed."),
        503: error_response_doc(
            503,
            "The solver ran out of its time budget, the request ran past its deadline, "
            "or (for a plan run in a solver worker) every worker is busy and the queue is full: retry after Retry-After.",
        ),
    },
)
async def plan(
    problem: PlanBody,
    settings: SettingsDep,
    run_in_worker: WorkerRunDep,
    request: Request,
    format: Annotated[
        FormatName | None,
        Query(description="csv: the samples as text/csv (as `Accept: text/csv`); json: the JSON response whatever Accept says."),
    ] = None,
) -> Response:
    """Solve one problem of a family (`method`).

    Units are yours, used consistently. Coefficients are ascending in the chosen `basis`; peaks are exact
    (from derivative roots), signed, with their instants. With `limits`, the answer checks them and reports
    the minimal uniform time scaling (or applies it with `time_scaling: "apply"`). With `?format=csv` or
    `Accept: text/csv` the answer is the samples only, as CSV: `time [s]`, then position, velocity and
    acceleration per joint (the body's units), every number round-trip exact.
    """
    chosen = requested_format(format, request.headers.get("accept"))
    table = None if chosen == DEFAULT_FORMAT else chosen  # a samples-only format (csv), written from the JSON's samples
    if table is not None and not PROFILE_FORMATS[problem.profile_format].columns:
        media = FORMATS[table].media_type.partition(";")[0]
        raise planner.InvalidProblem(
            f"profile_format '{problem.profile_format}' shapes the JSON samples, but {table.upper()} was asked for (format={table} or "
            f"Accept: {media}), whose rows are the sample columns: leave profile_format out (or 'columns'), or ask for JSON",
            loc=("profile_format",),
        )
    if runs_in_worker(problem, settings):  # awaited without a thread; 503 at once when the queue is full
        # a pending URDF robot: the body itself (parsed already, cached by the request), validated in full and built in the worker
        data = await run_in_worker(task_name(Kind.PLAN), await request.json() if problem.robot_pending else problem)  # JSON bytes
        if table is not None:
            return await run_in_threadpool(_table_response, table, orjson.loads(data), problem)
        return Response(data, media_type="application/json")
    return await run_in_threadpool(_solve_here, problem, table)  # a cheap plan: never behind the solver workers


def _solve_here(problem, table: str | None = None) -> Response:
    """Solve and serialize in the server process (a thread of the server's pool)."""
    body = planner.solve_problem(problem)
    if table is not None:
        return _table_response(table, body, problem)
    return NumpyJSONResponse(body)


def _table_response(name: str, body: dict, problem) -> Response:
    """The response's column samples in format ``name`` (planner.formats.FORMATS: csv), joints named as the body names them."""
    output = FORMATS[name]
    return Response(output.encode(body, problem.output.names(problem.dof)), media_type=output.media_type)
