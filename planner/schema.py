"""Request models of contract v1 (pydantic v2): one model per problem family, discriminated by ``method``.

The models validate everything a problem can get wrong, with messages that name the field and the rule,
and leave normalized numpy arrays behind (``problem.knot_times``, ``problem.knot_positions``, ...), so the families
never re-check their input. The HTTP service uses the same models as its request schema.

Units are the caller's, used consistently (the seeds use degrees and seconds). A joint-valued field is a
number for one joint or a list of ``dof`` numbers; in boundary values and limits a single number applies
to every joint. Joints are numbered from 0.
"""
from __future__ import annotations

import math
from operator import sub
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import AllowInfNan, BaseModel, ConfigDict, Discriminator, Field, Strict, Tag, model_validator
from pydantic_core import PydanticCustomError

from .caps import CAPS

Number = Annotated[
    float,
    Strict(),
    AllowInfNan(False),
    Field(ge=-CAPS.max_abs_value, le=CAPS.max_abs_value, description="A finite number (not a string or boolean)."),
]
PositiveNumber = Annotated[
    float, Strict(), AllowInfNan(False), Field(gt=0, le=CAPS.max_abs_value, description="A finite number > 0.")
]


def _number_or_list(value: Any) -> str:
    return "list" if isinstance(value, list) else "number"


JointVector = Annotated[list[Number], Field(min_length=1, max_length=CAPS.max_joints)]
JointValues = Annotated[
    Union[Annotated[Number, Tag("number")], Annotated[JointVector, Tag("list")]],
    Discriminator(_number_or_list),
    Field(description="One number for one joint (or for every joint), or a list with one number per joint."),
]
PositiveJointValues = Annotated[
    Union[
        Annotated[PositiveNumber, Tag("number")],
        Annotated[list[PositiveNumber], Field(min_length=1, max_length=CAPS.max_joints), Tag("list")],
    ],
    Discriminator(_number_or_list),
]
StrictInt = Annotated[int, Strict()]

QUANTITIES = ("velocity", "acceleration", "jerk")
_object_setattr = object.__setattr__  # sets the private slot without BaseModel.__setattr__


def _fail(kind: str, message: str) -> PydanticCustomError:
    return PydanticCustomError(kind, message)


def joint_rows(field: str, entries: list) -> np.ndarray:
    """A list of validated joint values (numbers, or lists of equal length) as an (N, dof) array."""
    try:
        rows = np.array(entries, dtype=float)
    except ValueError:  # numpy refuses ragged input: say which entry breaks the shape
        raise _ragged(field, entries) from None
    return rows[:, None] if rows.ndim == 1 else rows


def _ragged(field: str, entries: list) -> PydanticCustomError:
    """The error for joint values that mix numbers and lists, or lists of different lengths."""
    scalar = [not isinstance(e, list) for e in entries]
    if any(scalar):
        first = scalar.index(not scalar[0])
        return _fail("joint_count", f"{field}: entries mix numbers and lists ({field}[0] and {field}[{first}]); use lists of one value per joint everywhere")
    dof = len(entries[0])
    i, e = next((i, e) for i, e in enumerate(entries) if len(e) != dof)
    return _fail("joint_count", f"{field}[{i}] has {len(e)} joint values but {field}[0] has {dof}; every entry needs one value per joint")


def check_joint_count(field: str, value: Any, dof: int) -> None:
    """A joint-valued field must be a number or a list of dof numbers."""
    if isinstance(value, list) and len(value) != dof:
        raise _fail("joint_count", f"{field} has {len(value)} joint values but the problem has {dof} joints")


def broadcast(field: str, value: Any, dof: int) -> np.ndarray:
    """A joint-valued field as a (dof,) array: a number applies to every joint, a list needs dof entries."""
    if isinstance(value, list):
        check_joint_count(field, value, dof)
        return np.asarray(value, dtype=float)
    return np.array((float(value),) * dof)  # np.full costs twice as much for a few joints


def check_times(times: list[float]) -> np.ndarray:
    """Times as an (N,) array, strictly increasing, no interval below min_interval_fraction of the duration."""
    array = np.array(times, dtype=float)
    n = len(times)
    if n > 32:  # numpy's smallest step: its call overhead pays off from a few dozen times on
        smallest = float((array[1:] - array[:-1]).min())
    elif n > 1:
        smallest = min(map(sub, times[1:], times))
    else:
        smallest = math.inf  # one time: nothing to order
    duration = times[-1] - times[0]
    shortest = CAPS.min_interval_fraction * duration
    if not (smallest > 0 and smallest >= shortest):
        steps = [b - a for a, b in zip(times, times[1:])]
        i = next((i for i, step in enumerate(steps) if step <= 0), None)
        if i is not None:
            raise _fail("times_order", f"times must be strictly increasing: times[{i + 1}]={float(times[i + 1])!r} <= times[{i}]={float(times[i])!r}")
        i = next(i for i, step in enumerate(steps) if step < shortest)
        raise _fail(
            "times_spacing",
            f"times[{i + 1}]-times[{i}]={float(steps[i])!r} is too close: every interval must be at least "
            f"{CAPS.min_interval_fraction:g} of the duration {float(duration)!r}",
        )
    return array


class Limits(BaseModel):
    """Symmetric joint limits |q^(r)(t)| <= limit, in the caller's units per second^r."""

    model_config = ConfigDict(extra="forbid")
    velocity: PositiveJointValues | None = Field(None, description="Max |velocity| per joint (units/s).")
    acceleration: PositiveJointValues | None = Field(None, description="Max |acceleration| per joint (units/s^2).")
    jerk: PositiveJointValues | None = Field(None, description="Max |jerk| per joint (units/s^3).")


class _Problem(BaseModel):
    """Fields common to every family.

    The validator leaves the normalized arrays in ``__pydantic_private__`` ("_times", "_positions", "_limits"),
    which pydantic copies and pickles with the model. They are not declared as PrivateAttr: pydantic would
    then initialize the private dict of every instance itself, at ~2 us a parse.
    """

    model_config = ConfigDict(extra="forbid")
    limits: Limits | None = Field(None, description="Joint limits to check against (and to scale time to).")
    samples: StrictInt | None = Field(
        None, ge=2, le=CAPS.max_samples, description="Number of evenly spaced sample instants (default 101)."
    )
    sample_period: PositiveNumber | None = Field(None, description="Sample every this many seconds instead (the end is always included).")
    basis: Literal["local", "normalized", "absolute"] = Field(
        "local",
        description="Power basis of the returned coefficients: local (t - t_i), normalized ((t - t_i)/h_i) or absolute (t).",
    )
    time_scaling: Literal["report", "apply", "none"] | None = Field(
        None,
        description="Uniform time scaling to the limits: report the factor (default with limits), apply it, or none.",
    )
    profile_format: Literal["columns", "ros"] = Field(
        "columns",
        description="columns: samples as time/position/velocity/acceleration/jerk rows; ros: trajectory_msgs/JointTrajectory-style points.",
    )
    joint_names: Annotated[list[Annotated[str, Field(min_length=1, max_length=64)]], Field(max_length=CAPS.max_joints)] | None = Field(
        None, description="Names of the joints (default joint_0, joint_1, ...), used by profile_format 'ros'."
    )

    # --- normalized views, valid after validation (read from the private dict, set by _finish) ---
    @property
    def knot_times(self) -> np.ndarray:
        """(N,) knot times [s]."""
        return self.__pydantic_private__["_times"]

    @property
    def knot_positions(self) -> np.ndarray:
        """(N, dof) knot positions."""
        return self.__pydantic_private__["_positions"]

    @property
    def dof(self) -> int:
        return self.__pydantic_private__["_positions"].shape[1]

    @property
    def limit_arrays(self) -> dict[str, np.ndarray]:
        """{quantity: (dof,) limit} for the limits given."""
        return self.__pydantic_private__["_limits"]

    @property
    def scaling_mode(self) -> str:
        if self.time_scaling is not None:
            return self.time_scaling
        return "report" if self.__pydantic_private__["_limits"] else "none"

    def _finish(self, times: list[float], positions: list) -> int:
        """Common cross-field checks, then the normalized arrays; families call this from their validators. Returns dof."""
        knot_times = check_times(times)
        if len(positions) != len(times):
            raise _fail("count", f"positions has {len(positions)} entries but times has {len(times)}; give one position per time")
        knot_positions = joint_rows("positions", positions)
        n, dof = knot_positions.shape
        if n * dof > CAPS.max_knots_x_joints:
            raise _fail("cap", f"knots x joints = {n}x{dof} = {n * dof} is above the cap {CAPS.max_knots_x_joints}")
        samples = self.samples
        if samples is not None:
            if self.sample_period is not None:
                raise _fail("samples", "give samples or sample_period, not both")
            if samples * dof > CAPS.max_sample_values:
                raise _fail("cap", f"samples x joints = {samples}x{dof} is above the cap {CAPS.max_sample_values}")
        limits = {}
        if self.limits is not None:
            for q, value in self.limits.__dict__.items():  # the fields, in QUANTITIES order
                if value is not None:
                    limits[q] = broadcast(f"limits.{q}", value, dof)
        if self.joint_names is not None and len(self.joint_names) != dof:
            raise _fail("joint_count", f"joint_names has {len(self.joint_names)} names but the problem has {dof} joints")
        if not limits and self.time_scaling in ("report", "apply"):
            raise _fail("time_scaling", f"time_scaling '{self.time_scaling}' needs limits (velocity, acceleration or jerk)")
        _object_setattr(self, "__pydantic_private__", {"_times": knot_times, "_positions": knot_positions, "_limits": limits})
        return dof


class FourThreeFourProblem(_Problem):
    """4-3-4 pick-and-place: lift-off (degree 4), travel (degree 3), set-down (degree 4), C2 at t1 and t2."""

    method: Literal["four_three_four"]
    times: Annotated[list[Number], Field(min_length=4, max_length=4, description="[t0, t1, t2, tf] in s, strictly increasing.")]
    positions: Annotated[list[JointValues], Field(min_length=4, max_length=4, description="[q0, q1, q2, qf].")]
    start_velocity: JointValues = 0.0
    start_acceleration: JointValues = 0.0
    end_velocity: JointValues = 0.0
    end_acceleration: JointValues = 0.0

    @model_validator(mode="after")
    def _validate(self):
        dof = self._finish(self.times, self.positions)
        for f in ("start_velocity", "start_acceleration", "end_velocity", "end_acceleration"):
            check_joint_count(f, getattr(self, f), dof)
        return self


class CubicSplineProblem(_Problem):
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
            raise _fail("boundary", f"start_velocity/end_velocity apply to boundary 'clamped' only, not '{self.boundary}'")
        if self.boundary == "periodic":
            first, last = self.knot_positions[0], self.knot_positions[-1]
            scale = max(1.0, float(np.max(np.abs(self.knot_positions))))
            bad = np.flatnonzero(np.abs(first - last) > 1e-12 * scale)
            if bad.size:
                j = int(bad[0])
                raise _fail(
                    "periodic",
                    f"boundary 'periodic' needs the last position equal to the first: joint {j} has positions[0]={float(first[j])!r} and positions[-1]={float(last[j])!r}",
                )
        return self


class BoundaryState(BaseModel):
    model_config = ConfigDict(extra="forbid")
    position: JointValues
    velocity: JointValues = 0.0
    acceleration: JointValues = 0.0


class QuinticProblem(_Problem):
    """Quintic polynomial between two full states (position, velocity, acceleration)."""

    method: Literal["quintic"]
    times: Annotated[list[Number], Field(min_length=2, max_length=2, description="[t0, tf] in s.")]
    start: BoundaryState
    goal: BoundaryState

    @model_validator(mode="after")
    def _validate(self):
        dof = [len(p) if isinstance(p, list) else 1 for p in (self.start.position, self.goal.position)]
        if dof[0] != dof[1] or isinstance(self.start.position, list) != isinstance(self.goal.position, list):
            raise _fail("joint_count", f"goal.position has {dof[1]} joint values but start.position has {dof[0]}; both need one value per joint")
        dof = self._finish(self.times, [self.start.position, self.goal.position])
        for name, state in (("start", self.start), ("goal", self.goal)):
            check_joint_count(f"{name}.velocity", state.velocity, dof)
            check_joint_count(f"{name}.acceleration", state.acceleration, dof)
        return self


class ViaPointsProblem(_Problem):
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
        None, description="Integral of the squared derivative to minimize where constraints leave freedom (default acceleration for degree 3, jerk for 5)."
    )
    start_velocity: JointValues | None = 0.0
    end_velocity: JointValues | None = 0.0
    start_acceleration: JointValues | None = None
    end_acceleration: JointValues | None = None
    enforce_limits: Annotated[bool, Strict()] = Field(False, description="Solve a QP with the limits as inequality constraints.")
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
            raise _fail(
                "over_determined",
                f"via_points degree {self.degree} has {n_vars} coefficients per joint but {n_cons} conditions with "
                f"{', '.join(given)} imposed; leave some boundary values free (null) or use degree 5",
            )
        if self.degree == 3 and self.minimize == "snap":
            raise _fail("minimize", "minimize 'snap' is identically zero for degree 3; use acceleration or jerk")
        if self.enforce_limits:
            if not self.limit_arrays:
                raise _fail("enforce_limits", "enforce_limits needs limits (velocity, acceleration or jerk)")
            if len(self.times) > CAPS.max_qp_knots:
                raise _fail("cap", f"enforce_limits accepts at most {CAPS.max_qp_knots} knots, got {len(self.times)}")
        return self


PlanProblem = Annotated[
    Union[FourThreeFourProblem, CubicSplineProblem, QuinticProblem, ViaPointsProblem],
    Field(discriminator="method"),
]
