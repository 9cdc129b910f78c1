"""Trapezoidal (LSPB) point-to-point motion (seed 002 Q6): per joint, constant acceleration, coast, constant
deceleration (degrees 2-1-2), minimum time within the velocity and acceleration limits, or exactly ``duration``.
Through vias the joints stop at each one (``stop_at_vias``), or follow straight legs joined by parabolic blends.

The one-joint closed form is planner.profiles.trapezoidal; the synchronization across joints and the
assembly into one PiecewisePolynomial (the union of the joints' phase boundaries) planner.profiles.synchronization.
"""

from __future__ import annotations

import math
import time
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field, Strict, model_validator

from ..caps import CAPS
from ..errors import InfeasibleProblem, InvalidProblem, ShapeNotSupported
from ..profiles import trapezoidal as profile
from ..profiles.synchronization import JointPhases, ProfileKind, assemble, binding_phases, synchronize
from ..schema import Problem
from ..types import JointValues, Number, PositiveNumber, broadcast, check_joint_count, rule_error
from .family import Family, Solution

SYNCHRONIZATION_DESCRIPTION = (
    "time: every joint takes the slowest joint's minimum time (or the duration), each re-profiled to it; phase: the joints move "
    "on the straight joint-space line (collinear boundary velocities); none: each joint at its own minimum time, then holds its goal."
)


FIELD_NAMES = {
    "goal_velocity": "end_velocity",
    "velocity_limit": "limits.velocity",
    "acceleration_limit": "limits.acceleration",
    "jerk_limit": "limits.jerk",
}
"""The one-joint profiles' argument names as the body's fields (for the messages)."""


class PointToPointProblem(Problem):
    """Fields shared by the point-to-point profile families (trapezoidal, double_s)."""

    positions: Annotated[
        list[JointValues],
        Field(min_length=2, max_length=CAPS.max_knots, description="[start, via..., goal] positions; the joints stop at every via."),
    ]
    start_time: Number = Field(0.0, description="Time of the start in s.")
    start_velocity: JointValues = Field(0.0, description="Velocity at the start (units/s), within limits.velocity.")
    end_velocity: JointValues = Field(0.0, description="Velocity at the goal (units/s), within limits.velocity.")
    duration: PositiveNumber | None = Field(None, description="Take exactly this long (s) instead of the minimum time.")
    synchronization: Literal["time", "phase", "none"] = Field("time", description=SYNCHRONIZATION_DESCRIPTION)

    KIND: ClassVar[ProfileKind]
    """The one-joint profile, set by each family."""
    REQUIRED: ClassVar[tuple[str, ...]] = ()
    """The limits needed for the minimum time (without a duration)."""
    REQUIRED_WITH_DURATION: ClassVar[tuple[str, ...]] = ()
    """The limits needed with a duration."""
    WIDTH: ClassVar[int] = 3
    """Coefficients per phase: degree + 1."""

    def boundary(self) -> tuple[np.ndarray, ...]:
        """start, goal, start_velocity, end_velocity: (dof,) each (start and goal: the first and last positions), computed once
        per problem (the profiles and the analysis both read them)."""
        private = self.__pydantic_private__
        cached = private.get("_boundary")
        if cached is None:
            q, dof = self.knot_positions, self.dof
            cached = private["_boundary"] = (
                q[0],
                q[-1],
                broadcast("start_velocity", self.start_velocity, dof),
                broadcast("end_velocity", self.end_velocity, dof),
            )
        return cached

    def boundary_derivatives(self) -> dict[tuple[str, int], np.ndarray]:
        """The body's boundary velocities (and a family's fixed accelerations, ``_boundary_derivatives``), computed once per
        problem (the analysis reads them on every plan)."""
        private = self.__pydantic_private__
        cached = private.get("_boundary_derivatives")
        if cached is None:
            cached = private["_boundary_derivatives"] = self._boundary_derivatives()
        return dict(cached)

    def _boundary_derivatives(self) -> dict[tuple[str, int], np.ndarray]:
        """{("start", 1): start_velocity, ("end", 1): end_velocity}, (dof,) each: what Problem.boundary_derivatives reads
        from these fields, without its search through the conventions of the other families."""
        _, _, start_velocity, end_velocity = self.boundary()
        return {("start", 1): start_velocity, ("end", 1): end_velocity}

    def profile_limits(self) -> list[np.ndarray]:
        """One (dof,) array per KIND.quantities (inf where not limited)."""
        limits = self.limit_arrays
        return [limits[q] if q in limits else np.full(self.dof, math.inf) for q in self.KIND.quantities]

    @model_validator(mode="after")
    def _validate(self):
        start = self.start_time
        placeholder = [start + float(i) for i in range(len(self.positions))]  # the times are set below, from the profile
        dof = self._finish(placeholder, self.positions)
        for field in ("start_velocity", "end_velocity"):
            check_joint_count(field, getattr(self, field), dof)
        needed = self.REQUIRED_WITH_DURATION if self.duration is not None else self.REQUIRED
        missing = []
        for quantity in () if self.robot_pending else needed:  # a pending URDF robot's limits are checked where it is built
            values = self.limit_arrays.get(quantity)
            if values is None:
                missing.append(f"limits.{quantity}")
            elif not all(map(math.isfinite, values.tolist())):  # plain floats: a few joints
                missing.append(f"limits.{quantity} (joint(s) {np.flatnonzero(~np.isfinite(values)).tolist()} have none)")
        if missing:
            because = "a duration" if self.duration is not None else "the minimum time"
            raise rule_error("limits", f"{self.method} needs {' and '.join(missing)} for every joint to build {because}; give them in limits")
        if self.duration is not None and len(self.positions) > 2:
            raise rule_error("duration", f"duration is for a single move (2 positions), got {len(self.positions)} positions; leave it out for vias")
        if self.duration is not None and not math.isfinite(start + self.duration):
            raise rule_error("duration", f"start_time + duration = {start!r} + {self.duration!r} overflows floating point")
        if self.robot_pending:  # the profiles need the robot's limits: planned when the body is validated again in a solver worker
            return self
        started = time.perf_counter()
        try:
            trajectory, info = self.plan_profiles()
        except (InvalidProblem, InfeasibleProblem, ShapeNotSupported) as error:
            where = ".".join(FIELD_NAMES.get(str(part), str(part)) for part in error.errors[0]["loc"]) or "body"
            raise rule_error(error.kind, f"{where}: {error.message}") from None
        private = self.__pydantic_private__
        private["_times"] = np.array(info["arrival_times"])
        known = info.pop("known", {})  # what the builder knows exactly: the Solution's, not the solver record's
        private["_profile"] = (trajectory, {**info, "solve_time_s": time.perf_counter() - started}, known)
        return self

    def plan_profiles(self):
        _, _, v0, v1 = self.boundary()
        return synchronize(
            self.KIND, self.knot_positions, v0, v1, self.profile_limits(), self.synchronization, self.duration, self.start_time, self.WIDTH
        )


def _with_duration(q0, q1, v0, v1, velocity_limit, acceleration_limit, duration):
    return profile.profile_with_duration(q0, q1, v0, v1, velocity_limit, None if math.isinf(acceleration_limit) else acceleration_limit, duration)


class TrapezoidalProblem(PointToPointProblem):
    """Trapezoidal (LSPB) velocity profile per joint, start to goal: minimum time within limits.velocity and
    limits.acceleration (triangular when V^2/A >= |goal - start|), or exactly ``duration``."""

    method: Literal["trapezoidal"]
    stop_at_vias: Annotated[bool, Strict()] = Field(
        True,
        description="Through vias: true, stop at every via; false, linear segments with parabolic blends (the mstraj kind), "
        "at rest at the ends only, passing near each via (the blend cuts the corner).",
    )
    KIND: ClassVar[ProfileKind] = ProfileKind("trapezoidal", ("velocity", "acceleration"), profile.minimum_time_profile, _with_duration)
    REQUIRED: ClassVar[tuple[str, ...]] = ("velocity", "acceleration")

    def plan_profiles(self):
        if self.stop_at_vias or len(self.positions) == 2:
            return super().plan_profiles()
        _, _, v0, v1 = self.boundary()
        if v0.any() or v1.any() or self.synchronization != "time":
            raise InvalidProblem(
                "stop_at_vias false blends through the vias from rest to rest, each leg time-synchronized: give start_velocity and "
                "end_velocity 0 and synchronization 'time', or stop_at_vias true",
                loc=("stop_at_vias",),
            )
        velocity, acceleration = self.profile_limits()
        breaks, coefficients, arrivals = profile.blended_through_vias(self.knot_positions, velocity, acceleration, self.start_time)
        joints = [JointPhases(breaks, coefficients[:, j]) for j in range(self.dof)]
        info = {
            "synchronization": "time",
            "minimum_durations": [],
            "arrival_times": arrivals.tolist(),
            "binding_phases": binding_phases(joints, {"velocity": velocity, "acceleration": acceleration}),
        }
        return assemble(joints, self.WIDTH), info


def solve(problem: PointToPointProblem) -> Solution:
    """The validated problem's profile (built by its validator), with what its builder knows exactly (the compiled
    rest-to-rest path: peaks, knot states, a derivative bound)."""
    cached = problem.__pydantic_private__.get("_profile")
    if cached is None:
        started = time.perf_counter()
        trajectory, info = problem.plan_profiles()
        known = info.pop("known", {})
        cached = trajectory, {**info, "solve_time_s": time.perf_counter() - started}, known
    trajectory, info, known = cached
    return Solution(trajectory, {"backend": f"closed-form-{problem.KIND.name.replace('_', '-')}", **info}, **known)


FAMILY = Family(
    "trapezoidal",
    TrapezoidalProblem,
    own_solve=solve,
    summary="trapezoidal (LSPB) velocity profile per joint, minimum time or a given duration; time, phase or no synchronization",
    example="Robotics I exam of 7 January 2020, Ex. 4 Q6 (when a trapezoidal profile has a coast phase)",
    positional=("positions",),
    one_move=lambda problem: len(problem.positions) == 2,
)
