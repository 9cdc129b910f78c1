"""Quintic between two full states (seeds 002 and 003): position, velocity and acceleration at both ends."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..schema import Problem
from ..types import JointValues, Number, check_joint_count, rule_error
from .family import Family, QPRequest


class BoundaryState(BaseModel):
    model_config = ConfigDict(extra="forbid")
    position: JointValues
    velocity: JointValues = 0.0
    acceleration: JointValues = 0.0


class QuinticProblem(Problem):
    """Quintic polynomial between two full states (position, velocity, acceleration)."""

    method: Literal["quintic"]
    times: Annotated[list[Number], Field(min_length=2, max_length=2, description="[t0, tf] in s.")]
    start: BoundaryState = Field(description="State at t0: position (required), velocity and acceleration (default 0).")
    goal: BoundaryState = Field(description="State at tf: position (required), velocity and acceleration (default 0).")

    @model_validator(mode="after")
    def _validate(self):
        dof = [len(p) if isinstance(p, list) else 1 for p in (self.start.position, self.goal.position)]
        if dof[0] != dof[1] or isinstance(self.start.position, list) != isinstance(self.goal.position, list):
            raise rule_error("joint_count", f"goal.position has {dof[1]} joint values but start.position has {dof[0]}; both need one value per joint")
        dof = self._finish(self.times, [self.start.position, self.goal.position])
        for name, state in (("start", self.start), ("goal", self.goal)):
            check_joint_count(f"{name}.velocity", state.velocity, dof)
            check_joint_count(f"{name}.acceleration", state.acceleration, dof)
        return self


def conditions(problem: QuinticProblem, space) -> QPRequest:
    """On one quintic segment: position, velocity and acceleration at both ends (nothing is left free)."""
    q = problem.knot_positions
    for end, position, state in (("start", q[0], problem.start), ("end", q[1], problem.goal)):
        space.condition(segment=0, at=end, derivative=0, value=position)
        space.condition(segment=0, at=end, derivative=1, value=state.velocity)
        space.condition(segment=0, at=end, derivative=2, value=state.acceleration)
    return QPRequest(cost_order=3)


FAMILY = Family(
    "quintic",
    QuinticProblem,
    conditions=conditions,
    degrees=lambda problem: 5,
    summary="quintic between two full states (position, velocity, acceleration)",
    example="Robotics I exams, Ex. 3 and Ex. 4 (timing law; RP robot with bounds)",
    positional=("times", "start", "goal"),
    one_move=lambda problem: True,
)
