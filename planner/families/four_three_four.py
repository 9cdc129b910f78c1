"""4-3-4 pick-and-place (seed 000): lift-off quartic, travel cubic, set-down quartic.

14 coefficients per joint from 14 conditions: start and end states (position, velocity, acceleration),
positions at t1 and t2 on both sides, and velocity/acceleration continuity at t1 and t2. This direct
method has no trouble with repeated positions (q0 = q1, q2 = qf), where the closed form of seed 000 does.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ..schema import Problem
from ..types import JointValues, Number, check_joint_count
from .family import Family, QPRequest


class FourThreeFourProblem(Problem):
    """4-3-4 pick-and-place: lift-off (degree 4), travel (degree 3), set-down (degree 4), C2 at t1 and t2."""

    method: Literal["four_three_four"]
    times: Annotated[list[Number], Field(min_length=4, max_length=4, description="[t0, t1, t2, tf] in s, strictly increasing.")]
    positions: Annotated[list[JointValues], Field(min_length=4, max_length=4, description="[q0, q1, q2, qf].")]
    start_velocity: JointValues = Field(0.0, description="Velocity at t0 (units/s).")
    start_acceleration: JointValues = Field(0.0, description="Acceleration at t0 (units/s^2).")
    end_velocity: JointValues = Field(0.0, description="Velocity at tf (units/s).")
    end_acceleration: JointValues = Field(0.0, description="Acceleration at tf (units/s^2).")

    @model_validator(mode="after")
    def _validate(self):
        dof = self._finish(self.times, self.positions)
        for f in ("start_velocity", "start_acceleration", "end_velocity", "end_acceleration"):
            check_joint_count(f, getattr(self, f), dof)
        return self


def conditions(problem: FourThreeFourProblem, space) -> QPRequest:
    """On a space of degrees [4, 3, 4]: 14 conditions per joint, and the acceleration cost (nothing is left free)."""
    space.through_knots(problem.knot_positions, continuity=2)  # the positions at both ends of each segment, C2 at t1 and t2
    space.condition(segment=0, at="start", derivative=1, value=problem.start_velocity)
    space.condition(segment=0, at="start", derivative=2, value=problem.start_acceleration)
    space.condition(segment=2, at="end", derivative=1, value=problem.end_velocity)
    space.condition(segment=2, at="end", derivative=2, value=problem.end_acceleration)
    return QPRequest(cost_order=2)


FAMILY = Family(
    "four_three_four",
    FourThreeFourProblem,
    conditions=conditions,
    degrees=lambda problem: [4, 3, 4],
    summary="pick-and-place: lift-off quartic, travel cubic, set-down quartic, C2 at t1 and t2",
    example="Robotics I exam, Ex. 2 (4-3-4 pick-and-place)",
)
