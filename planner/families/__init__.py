"""The problem families: the registry, and the request union derived from it.

Each family is one file (``four_three_four``, ``cubic_spline``, ``quintic``, ``via_points``, ``trapezoidal``,
``double_s``: the order of MODULES) that holds its request model and its ``FAMILY = Family(...)`` record
(``planner.families.family``: the contract, ``Family``, ``QPRequest`` and ``Solution``).

To add a family:

1. write ``planner/families/<name>.py``: a model ``class <Name>Problem(planner.schema.Problem)`` with
   ``method: Literal["<name>"]``, its fields and a ``model_validator`` that calls ``self._finish(times,
   positions)`` (the shared checks and the normalized arrays); then either
   ``conditions(problem, space) -> QPRequest``, which records its conditions on the space it is given
   (``space.condition``, ``space.match``, ``space.through_knots``; a ``planner.qp.CoefficientSpace`` or the
   duration NLP's recording space, so it only records) and returns ``QPRequest(cost_order)`` (with the limits
   for a limit QP), and ``FAMILY = Family("<name>", <Name>Problem, conditions=conditions, degrees=lambda
   problem: <degree or one per segment>, summary=..., example=...)``; ``Family.solve`` then makes the space,
   records and solves it, and the NLP of optimized durations re-times it; or, for a closed form,
   ``own_solve(problem) -> Solution`` and ``FAMILY = Family("<name>", <Name>Problem, own_solve=..., ...)``;
   set the capability flags that hold (``free_knot_states``, ``task_space``, ``one_move``);
2. add ``"<name>"`` to ``MODULES`` below.

The plan and min-time request unions, every ``method`` Literal of the service, the docs' family table, the
constructors ``planner.<name>(...)``, the messages for options of another family and every reader of a
capability follow from here.
"""

from __future__ import annotations

from importlib import import_module
from typing import Annotated, Literal, Union

from pydantic import Field

from .family import Family

MODULES = ("four_three_four", "cubic_spline", "quintic", "via_points", "trapezoidal", "double_s")
FAMILIES: dict[str, Family] = {f.name: f for f in (import_module(f"{__package__}.{module}").FAMILY for module in MODULES)}
"""{method: Family}, in the order of MODULES."""

FamilyName = Literal[tuple(FAMILIES)]
"""The ``method`` values."""
PlanProblem = Annotated[Union[tuple(f.request_model for f in FAMILIES.values())], Field(discriminator="method")]  # noqa: UP007 (a union built from the registry)
"""The request model of a plan: the union of the families' models, discriminated by ``method``."""

__all__ = ["FAMILIES", "Family", "FamilyName", "PlanProblem"]
