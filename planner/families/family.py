"""What a problem family is: a record in the registry (``planner.families.FAMILIES``), and what its solve returns.

A family is one file that defines its request model (a ``planner.schema.Problem`` subclass with
``method: Literal["<name>"]``) and ``FAMILY = Family(name, request_model, summary=..., ...)``. A family whose
coefficients are linear in its data gives ``conditions(problem, space)`` and ``degrees``: it records its
conditions on the space it is given (a planner.qp.CoefficientSpace, or the duration NLP's recording space) and
returns the QPRequest the space is solved with; ``Family.solve`` then makes the space, records and solves. A
closed-form family (the point-to-point profiles) gives ``own_solve`` instead. Either way ``solve`` returns a
Solution.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..qp import CoefficientSpace
from ..trajectory import PiecewisePolynomial


@dataclass(frozen=True)
class QPRequest:
    """The QP a family asks of its space once its conditions are recorded: min sum int (q^(cost_order))^2 dt over
    them; with limits (the limit QP, ``enforce_limits``): also |q^(r)| <= limits[quantity] (dof,) each, units/s^r,
    and position_bounds (2, dof) [min; max] or None, by backend 'qpoases' or 'osqp'."""

    cost_order: int
    limits: dict[str, np.ndarray] | None = None
    backend: str = "qpoases"
    position_bounds: np.ndarray | None = None

    @property
    def limited(self) -> bool:
        """Whether the limit QP is asked for (not linear in the knot data: no duration NLP over it)."""
        return self.limits is not None

    def solve(self, space: CoefficientSpace) -> tuple[PiecewisePolynomial, dict]:
        """The space solved as asked: (trajectory, {"backend", "solve_time_s"})."""
        if self.limits is None:
            return space.solve(self.cost_order)
        return space.solve_with_limits(self.cost_order, self.limits, self.backend, position=self.position_bounds)


@dataclass(frozen=True)
class Solution:
    """What a family's solve returns. trajectory: the motion; solver: {"backend", "solve_time_s", ...} (the response's
    ``solver``); what a builder knows exactly, else None: peaks {quantity: (signed values (dof,), instants (dof,) [s])}
    (planner.analysis.peaks' form), knot_states (3, m+1, dof) position, velocity, acceleration at the breaks, bound: a
    bound on every derivative coefficient (planner.analysis.check_derivatives)."""

    trajectory: PiecewisePolynomial
    solver: dict
    peaks: dict | None = None
    knot_states: np.ndarray | None = None
    bound: float | None = None


@dataclass(frozen=True)
class Family:
    """name: the ``method`` value; request_model: its pydantic model (fields, rules, messages); summary: one line for
    the docs; example: what it is for, e.g. the worked problem it comes from; positional: the fields the named
    constructor ``planner.<name>(...)`` takes as positional arguments.

    How it solves, one of: conditions (problem, space) -> QPRequest with degrees (problem -> one degree, or one per
    segment): its conditions on a space with its knot times; own_solve: problem -> Solution (a closed form). The
    capability flags below are what the other layers read instead of listing family names."""

    name: str
    request_model: type
    summary: str
    example: str = ""
    positional: tuple[str, ...] = ("times", "positions")
    conditions: Callable[[Any, CoefficientSpace], QPRequest] | None = None
    degrees: Callable[[Any], int | list[int]] | None = None
    own_solve: Callable[[Any], Solution] | None = None
    free_knot_states: bool = False
    """Its interior knot velocities (and accelerations) are the solver's to choose: optimized durations may
    re-plan it through the same knots on other segment durations with the knot states free."""
    task_space: bool = False
    """A task plan's ``mapping.joint_spline.method`` may name it: it interpolates the IK configurations at the
    task path's knots (times and positions, no other required field)."""
    one_move: Callable[[Any], bool] = field(default=lambda problem: False)
    """problem -> whether it is one move between two end states that a peer can plan from the ends alone
    (Ruckig's single rest-to-rest or state-to-state move)."""

    def __post_init__(self):
        if (self.conditions is None) == (self.own_solve is None) or (self.conditions is None) != (self.degrees is None):
            raise ValueError(f"family {self.name!r} gives either conditions and degrees, or its own_solve")

    def space(self, problem, kind: type[CoefficientSpace] = CoefficientSpace) -> CoefficientSpace:
        """An empty space of this kind (CoefficientSpace or a subclass) on the problem's knot times and the family's degrees."""
        return kind(problem.knot_times, self.degrees(problem), problem.dof)

    def solve(self, problem) -> Solution:
        """The validated problem solved: its own solve, or its conditions recorded on a CoefficientSpace and solved as
        they ask."""
        if self.own_solve is not None:
            return self.own_solve(problem)
        space = self.space(problem)
        trajectory, solver = self.conditions(problem, space).solve(space)
        return Solution(trajectory, solver)
