"""POST /v1/plan: a plan body (contract v1) -> the trajectory, exactly as ``planner.plan(body)`` returns it."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
import orjson
from fastapi import APIRouter, Body, Query, Request, Response
from starlette.concurrency import run_in_threadpool

import planner
from api.deps import SettingsDep, WorkerRunDep
from api.responses import CSV_MEDIA_TYPE, NumpyJSONResponse, wants_csv
from api.schemas import CSV_EXAMPLE, PLAN_EXAMPLES, SEED_FOUR_THREE_FOUR, ErrorResponse, PlanResponse
from api.settings import Settings
from planner.contract import csv_text
from planner.families import PlanProblem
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
        422: {"model": ErrorResponse, "description": "A field breaks a rule, the problem is infeasible, or the solver failed."},
        503: {
            "model": ErrorResponse,
            "description": "The solver ran out of its time budget, the request ran past its deadline, "
            "or (for a plan run in a solver worker) every worker is busy and the queue is full: retry after Retry-After.",
        },
    },
)
async def plan(
    problem: PlanBody,
    settings: SettingsDep,
    run_in_worker: WorkerRunDep,
    request: Request,
    format: Annotated[
        Literal["json", "csv"] | None,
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
    csv = format == "csv" or (format is None and wants_csv(request.headers.get("accept")))
    if csv and problem.profile_format != "columns":
        raise planner.InvalidProblem(
            f"profile_format '{problem.profile_format}' shapes the JSON samples, but CSV was asked for (format=csv or Accept: text/csv), "
            "whose rows are the sample columns: leave profile_format out (or 'columns'), or ask for JSON",
            loc=("profile_format",),
        )
    if runs_in_worker(problem, settings):  # awaited without a thread; 503 at once when the queue is full
        # a pending URDF robot: the body itself (parsed already, cached by the request), validated in full and built in the worker
        data = await run_in_worker("plan", await request.json() if problem.robot_pending else problem)  # JSON bytes
        if csv:
            return await run_in_threadpool(_csv_response, orjson.loads(data)["samples"], problem)
        return Response(data, media_type="application/json")
    return await run_in_threadpool(_solve_here, problem, csv)  # a cheap plan: never behind the solver workers


def _solve_here(problem, csv: bool = False) -> Response:
    """Solve and serialize in the server process (a thread of the server's pool)."""
    body = planner.solve_problem(problem)
    if csv:
        return _csv_response(body["samples"], problem)
    return NumpyJSONResponse(body)


def _csv_response(samples: dict, problem) -> Response:
    """The column samples as text/csv, joints named as the body names them."""
    names = problem.joint_names or [f"joint_{j}" for j in range(problem.dof)]
    return Response(csv_text(samples, names), media_type=CSV_MEDIA_TYPE)
