"""Interpolating cubic spline (seed 001): C2 through N timed knots; clamped, natural or periodic ends.

4 coefficients per segment; conditions: both end positions of every segment, velocity and acceleration
continuity at interior knots, and two end conditions. Written in its knot states (positions and
velocities), only the acceleration continuity and the end conditions are left to solve: a tridiagonal
system for large N (cyclic for periodic ends).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ..caps import CAPS
from ..schema import Problem
from ..types import JointValues, Number, check_joint_count, rule_error
from .family import Family, QPRequest


class CubicSplineProblem(Problem):
    """Interpolating C2 cubic spline through N timed knots."""

    method: Literal["cubic_spline"]
    times: Annotated[list[Number], Field(min_length=2, max_length=CAPS.max_knots, description="N >= 2 knot times in s, strictly increasing.")]
    positions: Annotated[list[JointValues], Field(min_length=2, max_length=CAPS.max_knots, description="N knot positions.")]
    boundary: Literal["clamped", "natural", "periodic"] = Field(
        "clamped",
        description="clamped: given end velocities; natural: zero end accelerations; periodic: velocity and acceleration wrap around (first and last positions equal).",
    )
    start_velocity: JointValues = Field(0.0, description="Clamped start velocity (units/s).")
    end_velocity: JointValues = Field(0.0, description="Clamped end velocity (units/s).")

    @model_validator(mode="after")
    def _validate(self):
        dof = self._finish(self.times, self.positions)
        check_joint_count("start_velocity", self.start_velocity, dof)
        check_joint_count("end_velocity", self.end_velocity, dof)
        if self.boundary == "clamped":
            return self
        if {"start_velocity", "end_velocity"} & self.model_fields_set:
            raise rule_error("boundary", f"start_velocity/end_velocity apply to boundary 'clamped' only, not '{self.boundary}'")
        if self.boundary == "periodic":
            first, last = self.knot_positions[0], self.knot_positions[-1]
            scale = max(1.0, float(np.max(np.abs(self.knot_positions))))
            bad = np.flatnonzero(np.abs(first - last) > 1e-12 * scale)
            if bad.size:
                j = int(bad[0])
                raise rule_error(
                    "periodic",
                    f"boundary 'periodic' needs the last position equal to the first: joint {j} has positions[0]={float(first[j])!r} and positions[-1]={float(last[j])!r}",
                )
        return self


def conditions(problem: CubicSplineProblem, space) -> QPRequest:
    """On a cubic space: through the knots, C2, and the two end conditions of the boundary."""
    q = problem.knot_positions
    m = q.shape[0] - 1
    space.through_knots(q, continuity=2)
    if problem.boundary == "clamped":
        space.condition(segment=0, at="start", derivative=1, value=problem.start_velocity)
        space.condition(segment=m - 1, at="end", derivative=1, value=problem.end_velocity)
    elif problem.boundary == "natural":
        space.condition(segment=0, at="start", derivative=2, value=0.0)
        space.condition(segment=m - 1, at="end", derivative=2, value=0.0)
    else:  # periodic: velocity and acceleration wrap around
        space.match(segment=m - 1, at="end", to_segment=0, to_at="start", derivative=1)
        space.match(segment=m - 1, at="end", to_segment=0, to_at="start", derivative=2)
    return QPRequest(cost_order=2)


FAMILY = Family(
    "cubic_spline",
    CubicSplineProblem,
    conditions=conditions,
    degrees=lambda problem: 3,
    summary="C2 cubic spline through N timed knots; clamped, natural or periodic ends",
    example="Robotics I exam, Ex. 4 (cubic spline, peaks, uniform time scaling)",
    free_knot_states=True,
    task_space=True,
)
