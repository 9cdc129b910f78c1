"""GET /v1/problems and /v1/problems/{name}: the worked-problem library (``problems/``, read once from package data)."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

import problems
from api.schemas import ErrorResponse
from planner.families import FamilyName
from planner.task.schema import TaskPlanRequest

router = APIRouter(prefix="/v1", tags=["problems"])

TaskPlanMethod = TaskPlanRequest.model_fields["method"].annotation
"""The ``method`` of a task-plan body (``Literal["task_plan"]``), from its model."""


class ProblemSummary(BaseModel):
    name: str = Field(description="Slug; GET /v1/problems/{name} returns the problem.")
    title: str
    method: FamilyName | TaskPlanMethod = Field(description="The body's method: a plan family, or task_plan (POST /v1/task-plan).")
    source: str = Field(description="Where the numbers come from, e.g. 'seed 001, Exercise 4'.")
    endpoint: Literal["/v1/plan", "/v1/min-time", "/v1/task-plan"] = Field(description="The endpoint the body is for.")


class ExpectedValue(BaseModel):
    path: str = Field(description="Dotted path into the response, e.g. 'peaks.velocity.0.value'.")
    value: float | list[float] | None = Field(None, description="Expected number(s), within `tolerance` (absolute).")
    tolerance: float | None = None
    min: float | None = Field(None, description="Inclusive lower bound.")
    max: float | None = Field(None, description="Inclusive upper bound.")
    equals: Any = Field(None, description="Exact value (booleans, strings, integers).")
    note: str | None = Field(None, description="Where the number comes from.")


class Problem(ProblemSummary):
    description: str | None = None
    body: dict[str, Any] = Field(description="The request body, ready to POST to `endpoint`.")
    expected: list[ExpectedValue] = Field(description="What the response must reproduce.")


@router.get("/problems", response_model=list[ProblemSummary], summary="List the worked problems")
def list_problems() -> list[dict]:
    """The worked problems (seed exercises and regression cases), sorted by name."""
    return [problems.summary(p) for p in problems.all_problems().values()]


@router.get(
    "/problems/{name}",
    response_model=Problem,
    response_model_exclude_unset=True,
    summary="One worked problem: body and expected results",
    responses={404: {"model": ErrorResponse, "description": "No problem of that name (or not a plain slug)."}},
)
def get_problem(name: str) -> dict:
    """The problem's body (for its `endpoint`) and the values the answer must reproduce."""
    problem = problems.get(name)
    if problem is None:
        shown = name if len(name) <= 80 else name[:80] + "..."
        raise HTTPException(
            status_code=404,
            detail=[{"loc": ["path", "name"], "msg": f"no problem named {shown!r}; GET /v1/problems lists them", "type": "not_found"}],
        )
    return {**problem, "method": problem["body"]["method"]}
