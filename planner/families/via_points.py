"""Via-point spline (seed 004): degree 3 (C2) or 5 (C4) through start, vias and goal.

Conditions: both end positions of every segment, continuity of derivatives 1..degree-1 at the vias, and
the boundary velocities/accelerations that are given. Those left free (null) become the QP's decision
variables, chosen by the cost (`minimize`) and, with `enforce_limits`, by the limit inequalities too.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, Strict, model_validator

from ..caps import CAPS
from ..schema import Problem
from ..types import JointValues, Number, broadcast, check_joint_count, rule_error
from .family import Family, QPRequest


class ViaPointsProblem(Problem):
    """Spline through start, via points and goal: degree 3 (C2) or 5 (C4), with an optional limit QP.

    A boundary velocity or acceleration set to null is left free: the cost chooses it. When absent,
    velocities default to 0 and accelerations to 0 for degree 5 and free for degree 3 (a C2 cubic spline
    has no room for them once the end velocities are fixed).
    """

    method: Literal["via_points"]
    times: Annotated[list[Number], Field(min_length=2, max_length=CAPS.max_knots, description="Times of start, vias and goal in s.")]
    positions: Annotated[list[JointValues], Field(min_length=2, max_length=CAPS.max_knots, description="Start, via and goal positions.")]
    degree: Literal[3, 5] = Field(3, description="3: cubic, C2. 5: quintic, C4.")
    minimize: Literal["acceleration", "jerk", "snap"] | None = Field(
        None,
        description="Integral of the squared derivative to minimize where constraints leave freedom (default acceleration for degree 3, jerk for 5).",
    )
    start_velocity: JointValues | None = Field(0.0, description="Velocity at the start (units/s); null: free, chosen by the cost.")
    end_velocity: JointValues | None = Field(0.0, description="Velocity at the goal (units/s); null: free, chosen by the cost.")
    start_acceleration: JointValues | None = Field(
        None, description="Acceleration at the start (units/s^2); null: free. Absent: 0 for degree 5, free for degree 3."
    )
    end_acceleration: JointValues | None = Field(
        None, description="Acceleration at the goal (units/s^2); null: free. Absent: 0 for degree 5, free for degree 3."
    )
    enforce_limits: Annotated[bool, Strict()] = Field(
        False, description="Solve a QP with the limits (position bounds included) as inequality constraints."
    )
    qp_solver: Literal["qpoases", "osqp"] = Field("qpoases", description="Backend of the limit QP: CasADi conic qpOASES, or OSQP through qpsolvers.")

    @property
    def cost_order(self) -> int:
        name = self.minimize or ("acceleration" if self.degree == 3 else "jerk")
        return {"acceleration": 2, "jerk": 3, "snap": 4}[name]

    def _boundary_values(self) -> dict[str, Any]:
        """{field: value as given, or None (free)} for the four boundary derivatives, unset accelerations resolved."""
        unset = 0.0 if self.degree == 5 else None
        fields_set = self.model_fields_set
        return {
            "start_velocity": self.start_velocity,
            "end_velocity": self.end_velocity,
            "start_acceleration": self.start_acceleration if "start_acceleration" in fields_set else unset,
            "end_acceleration": self.end_acceleration if "end_acceleration" in fields_set else unset,
        }

    def boundary_state(self) -> dict[str, np.ndarray | None]:
        """{field: (dof,) or None (free)} for the four boundary derivatives."""
        dof = self.dof
        return {f: None if v is None else broadcast(f, v, dof) for f, v in self._boundary_values().items()}

    @model_validator(mode="after")
    def _validate(self):
        dof = self._finish(self.times, self.positions)
        given = {f: v for f, v in self._boundary_values().items() if v is not None}
        for f, value in given.items():
            check_joint_count(f, value, dof)
        m = len(self.times) - 1
        n_cons = 2 * m + (self.degree - 1) * (m - 1) + len(given)
        n_vars = (self.degree + 1) * m
        if n_cons > n_vars:
            raise rule_error(
                "over_determined",
                f"via_points degree {self.degree} has {n_vars} coefficients per joint but {n_cons} conditions with "
                f"{', '.join(given)} imposed; leave some boundary values free (null) or use degree 5",
            )
        if self.degree == 3 and self.minimize == "snap":
            raise rule_error("minimize", "minimize 'snap' is identically zero for degree 3; use acceleration or jerk")
        if self.enforce_limits:
            if not self.limit_arrays and self.position_bounds is None and not self.robot_pending:
                raise rule_error("enforce_limits", "enforce_limits needs limits (position, velocity, acceleration or jerk)")
            if len(self.times) > CAPS.max_qp_knots:
                raise rule_error("cap", f"enforce_limits accepts at most {CAPS.max_qp_knots} knots, got {len(self.times)}")
        return self


BOUNDARY = {  # field: (end of the motion, derivative order)
    "start_velocity": ("start", 1),
    "end_velocity": ("end", 1),
    "start_acceleration": ("start", 2),
    "end_acceleration": ("end", 2),
}


def conditions(problem: ViaPointsProblem, space) -> QPRequest:
    """On a space of the problem's degree: through the knots, C(degree-1), the given boundary values and as many free
    ones as the coefficients leave room for; the QP of the cost, or the limit QP with enforce_limits."""
    q, degree = problem.knot_positions, problem.degree
    m = q.shape[0] - 1
    state = problem.boundary_state()
    free = tuple(state[f] is None for f in BOUNDARY)
    space.through_knots(q, continuity=degree - 1)
    missing = (degree + 1) * m - (2 * m + (degree - 1) * (m - 1) + free.count(False))
    for field, (end, order) in BOUNDARY.items():
        segment = 0 if end == "start" else m - 1
        if state[field] is not None:
            space.condition(segment=segment, at=end, derivative=order, value=state[field])
        elif missing > 0:  # a free boundary value: a decision variable of the QP
            space.condition(segment=segment, at=end, derivative=order, value=None)
            missing -= 1
    if problem.enforce_limits:
        return QPRequest(problem.cost_order, problem.limit_arrays, problem.qp_solver, problem.position_bounds)
    return QPRequest(problem.cost_order)


FAMILY = Family(
    "via_points",
    ViaPointsProblem,
    conditions=conditions,
    degrees=lambda problem: problem.degree,
    summary="degree 3 (C2) or 5 (C4) spline through via points; minimize acceleration/jerk/snap; optional limit QP",
    example="Robotics I exam, Ex. 4 (a via point of a PR robot)",
    free_knot_states=True,
    task_space=True,
)
