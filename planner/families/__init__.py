"""The problem families: the registry, and the request union derived from it.

Each family is one file (``four_three_four``, ``cubic_spline``, ``quintic``, ``via_points``) that holds its
request model, its solve and its ``FAMILY = Family(...)`` record (``planner.families.family``).

To add a family:

1. write ``planner/families/<name>.py``: a model ``class <Name>Problem(planner.schema.Problem)`` with
   ``method: Literal["<name>"]``, its fields and a ``model_validator`` that calls ``self._finish(times,
   positions)`` (the shared checks and the normalized arrays); ``solve(problem)``, which records its
   conditions on a ``planner.qp.CoefficientSpace`` and returns ``space.solve(cost_order)``; and
   ``FAMILY = Family("<name>", <Name>Problem, solve, summary=..., example=...)``;
2. add ``"<name>"`` to ``MODULES`` below.

The plan and min-time request unions, every ``method`` Literal of the service, the docs' family table, the
constructors ``planner.<name>(...)`` and the messages for options of another family follow from here.
"""

from __future__ import annotations

from importlib import import_module
from typing import Annotated, Literal, Union

from pydantic import Field

from .family import Family

MODULES = ("four_three_four", "cubic_spline", "quintic", "via_points", "trapezoidal", "double_s")
FAMILIES: dict[str, Family] = {f.name: f for f in (import_module(f"{__package__}.{module}").FAMILY for module in MODULES)}
"""{method: Family}, in the order of MODULES."""

MethodName = Literal[tuple(FAMILIES)]
"""The ``method`` values."""
PlanProblem = Annotated[Union[tuple(f.request_model for f in FAMILIES.values())], Field(discriminator="method")]  # noqa: UP007 (a union built from the registry)
"""The request model of a plan: the union of the families' models, discriminated by ``method``."""

__all__ = ["FAMILIES", "Family", "MethodName", "PlanProblem"]
