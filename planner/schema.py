"""The request schema (pydantic v2): limits, and ``Problem``, the fields and rules every family shares (the number
and joint-value types are ``planner.types``; the output options ``planner.formats.OutputOptions``, flat here). Each
family's own model lives in its file (``planner.families``), and the union of them, discriminated by ``method``, is
``planner.families.PlanProblem``.

The models validate everything a problem can get wrong, with messages that name the field and the rule,
and leave normalized numpy arrays behind (``problem.knot_times``, ``problem.knot_positions``, ...), so the families
never re-check their input. The HTTP service uses the same models as its request schema.

Units are the caller's, used consistently (the seeds use degrees and seconds). A joint-valued field is a
number for one joint or a list of ``dof`` numbers; in boundary values and limits a single number applies
to every joint. Joints are numbered from 0.
"""

from __future__ import annotations

import functools
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator
from pydantic_core import PydanticCustomError

from .caps import CAPS
from .errors import InvalidProblem
from .formats import OUTPUT_FIELDS, OutputOptions
from .limits import POSITION, QUANTITIES
from .types import Number, PositiveJointValues, broadcast, check_times, joint_rows, rule_error

_object_setattr = object.__setattr__  # sets the private slot without BaseModel.__setattr__


def _pair_or_pairs(value: Any) -> str:
    return "pairs" if isinstance(value, list) and value and isinstance(value[0], list) else "pair"


PositionPair = Annotated[list[Number], Field(min_length=2, max_length=2, description="[min, max] position, min < max.")]
PositionBounds = Annotated[
    Annotated[PositionPair, Tag("pair")] | Annotated[list[PositionPair], Field(min_length=1, max_length=CAPS.max_joints), Tag("pairs")],
    Discriminator(_pair_or_pairs),
    Field(description="[min, max] for every joint, or a list with one [min, max] per joint (units; min < max)."),
]


class Limits(BaseModel):
    """Joint limits: symmetric |q^(r)(t)| <= limit for velocity, acceleration and jerk, in the caller's units
    per second^r, and an interval min <= q(t) <= max for the position."""

    model_config = ConfigDict(extra="forbid")
    velocity: PositiveJointValues | None = Field(None, description="Max |velocity| per joint (units/s).")
    acceleration: PositiveJointValues | None = Field(None, description="Max |acceleration| per joint (units/s^2).")
    jerk: PositiveJointValues | None = Field(None, description="Max |jerk| per joint (units/s^3).")
    position: PositionBounds | None = Field(
        None,
        description="Position bounds [min, max] (units), min < max: one pair for every joint, or a list of one pair per joint. "
        "Checked exactly (extremes from the roots of the velocity); uniform time scaling cannot change positions.",
    )

    @model_validator(mode="after")
    def _ordered(self):
        bounds = self.position
        if bounds is not None:
            pairs = bounds if isinstance(bounds[0], list) else [bounds]
            for j, (lower, upper) in enumerate(pairs):
                if not lower < upper:
                    where = f"limits.position[{j}]" if isinstance(bounds[0], list) else "limits.position"
                    raise rule_error("position_order", f"{where} = [{lower!r}, {upper!r}]: min must be below max; give [min, max] with min < max")
        return self

    def position_bounds(self, dof: int) -> np.ndarray | None:
        """(2, dof) [min; max] per joint, or None without position limits (a single pair applies to every joint)."""
        bounds = self.position
        if bounds is None:
            return None
        if isinstance(bounds[0], list):
            if len(bounds) != dof:
                raise rule_error(
                    "joint_count",
                    f"limits.position has {len(bounds)} [min, max] pairs but the problem has {dof} joints; give one pair per joint, "
                    "or a single [min, max] (not nested) for every joint",
                )
            return np.array(bounds, dtype=float).T.copy()
        return np.array([[float(bounds[0])] * dof, [float(bounds[1])] * dof])


ROBOT_DESCRIPTION = (
    'The robot these joints belong to: a catalogue name ("panda", GET /v1/robots), {"name": ...}, a DH table '
    '{"dh": {"convention", "joints": [...]}, "tool"?: pose} or a URDF {"urdf": "<robot ...>", "tip": "frame"}. Its joint count must '
    "match the problem's. Its joint limits (position, velocity, acceleration, jerk) apply to every quantity `limits` does not give "
    "(the body's limits override it quantity by quantity); positions are then in its units (rad, m)."
)


def defers_robot(spec: Any) -> bool:
    """True if the validated robot spec is a URDF and URDF builds are deferred here (``planner.robots.urdf_builds_deferred``)."""
    if spec is None:
        return False
    from .robots.schema import URDFRobotSpec, urdf_deferred  # loaded already: the spec is one of its models

    return urdf_deferred() and isinstance(spec, URDFRobotSpec)


def robot_model(spec):
    """The planner.robots.Robot of a validated robot spec (built once per process: a catalogue robot cached by its name, a
    DH or URDF one by the hash of its spec). Imported here on first use: Pinocchio loads only for problems with a robot."""
    from .robots import robot_from_spec

    return robot_from_spec(spec)


def robot_limits(robot, dof: int, limits: dict[str, np.ndarray], position_bounds: np.ndarray | None) -> tuple[dict, np.ndarray | None, dict]:
    """The limits of a problem with a robot: the body's (limits {quantity: (dof,)}, position_bounds (2, dof)
    or None) and, for each quantity they leave out, the robot's (a quantity no joint of the robot limits is
    left out; an absent position bound is infinite). Returns (limits in QUANTITIES order, position bounds,
    sources {quantity: "body" | "robot"} of every quantity that applies)."""
    if robot.dof != dof:
        raise rule_error(
            "joint_count",
            f"robot {robot.name!r} has {robot.dof} joints but the problem has {dof}; give one position per joint of the robot, or another robot",
        )
    sources = {q: "body" for q in limits}
    merged = dict(limits)
    for q in QUANTITIES:
        given = getattr(robot, f"{q}_limits")
        if q in merged or given is None:
            continue
        given = np.asarray(given, dtype=float).reshape(dof)
        if not np.isfinite(given).any():
            continue
        merged[q], sources[q] = given, "robot"
    if position_bounds is not None:
        sources[POSITION] = "body"
    else:
        bounds = np.asarray(robot.position_limits, dtype=float).reshape(dof, 2).T.copy()
        if np.isfinite(bounds).any():
            position_bounds, sources[POSITION] = bounds, "robot"
    return {q: merged[q] for q in QUANTITIES if q in merged}, position_bounds, sources


_SAMPLES, _SAMPLE_PERIOD, _DURATION_ROUNDING, _BASIS, _PROFILE_FORMAT, _JOINT_NAMES = (
    OUTPUT_FIELDS[name] for name in ("samples", "sample_period", "duration_rounding", "basis", "profile_format", "joint_names")
)


BOUNDARY_FIELDS = {"start_velocity": ("start", 1), "end_velocity": ("end", 1), "start_acceleration": ("start", 2), "end_acceleration": ("end", 2)}
"""The flat boundary-value fields of the families, and the (end, order) each gives (Problem.boundary_derivatives)."""
BOUNDARY_STATES = (("start", "start"), ("end", "goal"))
"""The boundary-state fields (a state model with velocity and acceleration) of the families, and the end each gives."""


@functools.cache
def _boundary_conventions(model: type) -> tuple[bool, tuple, tuple, bool]:
    """Which of the boundary conventions a request model has, looked up once per model (Problem.boundary_derivatives runs on
    every plan, and a missing attribute of a pydantic model class costs its metaclass's __getattr__): (its own
    boundary_state(), the (end, field) of BOUNDARY_STATES it has, the fields of BOUNDARY_FIELDS it has, a ``boundary`` field)."""
    fields = model.model_fields
    return (
        callable(getattr(model, "boundary_state", None)),
        tuple((end, field) for end, field in BOUNDARY_STATES if field in fields),
        tuple(field for field in BOUNDARY_FIELDS if field in fields),
        "boundary" in fields,
    )


class Problem(BaseModel):
    """Fields common to every family.

    The validator leaves the normalized arrays in ``__pydantic_private__`` ("_times", "_positions", "_limits",
    "_position_bounds", "_limit_sources"),
    which pydantic copies and pickles with the model. They are not declared as PrivateAttr: pydantic would
    then initialize the private dict of every instance itself, at ~2 us a parse. ``robot`` keeps the
    validated spec (picklable); ``robot_model`` builds the Robot from it.
    """

    model_config = ConfigDict(extra="forbid")
    limits: Limits | None = Field(None, description="Joint limits to check against (and to scale time to).")
    # the output options, declared once (planner.formats.OutputOptions), flat here at their places on the wire
    samples: _SAMPLES.annotation = _SAMPLES
    sample_period: _SAMPLE_PERIOD.annotation = _SAMPLE_PERIOD
    duration_rounding: _DURATION_ROUNDING.annotation = _DURATION_ROUNDING
    basis: _BASIS.annotation = _BASIS
    time_scaling: Literal["report", "apply", "none"] | None = Field(
        None,
        description="Uniform time scaling to the limits: report the factor (default with limits), apply it, or none.",
    )
    profile_format: _PROFILE_FORMAT.annotation = _PROFILE_FORMAT
    joint_names: _JOINT_NAMES.annotation = _JOINT_NAMES
    robot: Any = Field(None, description=ROBOT_DESCRIPTION, json_schema_extra={"type": ["string", "object", "null"]})

    @field_validator("robot", mode="before")
    @classmethod
    def _robot_spec(cls, value: Any):
        if value is None:
            return None
        from .robots import CATALOGUE, parse_robot_spec
        from .robots.schema import CatalogueRobotSpec

        try:
            spec = parse_robot_spec(value)
        except InvalidProblem as error:
            raise rule_error("robot", error.message) from None
        name = spec if isinstance(spec, str) else spec.name if isinstance(spec, CatalogueRobotSpec) else None
        if name is not None and name not in CATALOGUE:
            raise rule_error(
                "robot", f"robot {name!r} is not in the catalogue: give one of {', '.join(CATALOGUE)} (GET /v1/robots), or a DH table or URDF"
            )
        return spec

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
        """{quantity: (dof,) limit} for the velocity, acceleration and jerk limits that apply (not the position's):
        the body's, else the robot's (inf for a robot joint without one)."""
        return self.__pydantic_private__["_limits"]

    @property
    def position_bounds(self) -> np.ndarray | None:
        """(2, dof) [min; max] position per joint: limits.position, else the robot's (a side may be infinite), or None."""
        return self.__pydantic_private__["_position_bounds"]

    @property
    def limit_sources(self) -> dict[str, str] | None:
        """{quantity: "body" (the body's limits) | "robot"} for every limit that applies (position included), or None without a robot."""
        return self.__pydantic_private__.get("_limit_sources")

    @property
    def robot_pending(self) -> bool:
        """True if ``robot`` is a URDF whose build was deferred (``urdf_builds_deferred``): the robot's joint count and limits,
        and the rules that read them, are not checked yet; such a problem is validated again, and solved, in a solver worker."""
        return self.__pydantic_private__.get("_robot_pending", False)

    @property
    def output(self) -> OutputOptions:
        """The output options of this request (samples, sample_period, duration_rounding, basis, profile_format, joint_names)."""
        return OutputOptions.model_construct(**{name: getattr(self, name) for name in OUTPUT_FIELDS})

    @property
    def robot_model(self):
        """The planner.robots.Robot of ``robot``, or None."""
        return None if self.robot is None else robot_model(self.robot)

    def boundary_derivatives(self) -> dict[tuple[str, int], np.ndarray]:
        """{(end, order): (dof,) value}: the velocities (order 1) and accelerations (order 2) the motion has at its
        "start" and "end" by the body (given, or fixed by the family: zero for rest-to-rest ends, a natural
        spline's zero accelerations); a free end value is left out. The default reads the conventions of the
        families: ``boundary_state()`` (via_points), ``start``/``goal`` states with velocity and acceleration,
        the fields ``start_velocity``, ``end_velocity``, ``start_acceleration``, ``end_acceleration``, and a
        cubic spline's ``boundary``. A family whose ends follow other fields overrides it. The response writes
        these values into its first and last knot and sample (``planner.plan.exact_states``)."""
        dof = self.dof
        given = {}
        own_state, states, values, has_boundary = _boundary_conventions(type(self))
        if own_state:
            for field, value in self.boundary_state().items():
                if field in BOUNDARY_FIELDS and value is not None:
                    given[BOUNDARY_FIELDS[field]] = np.asarray(value, dtype=float)
            return given
        for end, field in states:
            state = getattr(self, field)
            if isinstance(state, BaseModel):
                for order, name in ((1, "velocity"), (2, "acceleration")):
                    value = getattr(state, name, None)
                    if value is not None:
                        given[end, order] = broadcast(f"{field}.{name}", value, dof)
        for field in values:
            value = getattr(self, field)
            if value is not None:
                given[BOUNDARY_FIELDS[field]] = broadcast(field, value, dof)
        boundary = self.boundary if has_boundary else None
        if boundary in ("natural", "periodic"):  # cubic spline: no end velocity is given; natural ends have zero acceleration
            given = {key: value for key, value in given.items() if key[1] != 1}
            if boundary == "natural":
                given["start", 2] = given["end", 2] = np.zeros(dof)
        return given

    @property
    def scaling_mode(self) -> str:
        if self.time_scaling is not None:
            return self.time_scaling
        return "report" if self.__pydantic_private__["_limits"] else "none"

    def with_times(self, times) -> Problem:
        """The same problem on other knot times (N,) [s], strictly increasing (checked; nothing else is
        re-validated: the positions and options are unchanged). For re-planning the same family."""
        try:
            knot_times = check_times(list(map(float, times)))
        except PydanticCustomError as error:
            raise InvalidProblem(error.message(), loc=("times",)) from None
        if knot_times.size != self.knot_times.size:
            raise InvalidProblem(f"with_times needs {self.knot_times.size} times, got {knot_times.size}", loc=("times",))
        copy = self.model_copy(update={"times": knot_times.tolist()})
        _object_setattr(copy, "__pydantic_private__", {**self.__pydantic_private__, "_times": knot_times})
        return copy

    def _finish(self, times: list[float], positions: list) -> int:
        """Common cross-field checks, then the normalized arrays; families call this from their validators. Returns dof."""
        knot_times = check_times(times)
        if len(positions) != len(times):
            raise rule_error("count", f"positions has {len(positions)} entries but times has {len(times)}; give one position per time")
        knot_positions = joint_rows("positions", positions)
        n, dof = knot_positions.shape
        if n * dof > CAPS.max_knots_x_joints:
            raise rule_error("cap", f"knots x joints = {n}x{dof} = {n * dof} is above the cap {CAPS.max_knots_x_joints}")
        samples = self.samples
        if samples is not None:
            if self.sample_period is not None:
                raise rule_error("samples", "give samples or sample_period, not both")
            if samples * dof > CAPS.max_sample_values:
                raise rule_error("cap", f"samples x joints = {samples}x{dof} is above the cap {CAPS.max_sample_values}")
        if self.duration_rounding != "none" and self.sample_period is None:
            raise rule_error(
                "duration_rounding",
                f"duration_rounding '{self.duration_rounding}' rounds the duration up to a whole number of sample periods: give sample_period "
                "(seconds), or leave duration_rounding 'none'",
            )
        limits, position_bounds = {}, None
        if self.limits is not None:
            for q, value in self.limits.__dict__.items():  # the fields, in QUANTITIES order, then position
                if value is not None and q != "position":
                    limits[q] = broadcast(f"limits.{q}", value, dof)
            position_bounds = self.limits.position_bounds(dof)
        sources = None
        pending = self.robot is not None and defers_robot(self.robot)
        if self.robot is not None and not pending:
            try:
                robot = robot_model(self.robot)
            except InvalidProblem as error:
                raise rule_error("robot", error.message) from None
            limits, position_bounds, sources = robot_limits(robot, dof, limits, position_bounds)
        if self.joint_names is not None and len(self.joint_names) != dof:
            raise rule_error("joint_count", f"joint_names has {len(self.joint_names)} names but the problem has {dof} joints")
        if not limits and self.time_scaling in ("report", "apply") and not pending:
            because = (
                ": uniform scaling leaves positions unchanged, so limits.position alone gives it nothing to meet"
                if position_bounds is not None
                else ""
            )
            raise rule_error("time_scaling", f"time_scaling '{self.time_scaling}' needs limits (velocity, acceleration or jerk){because}")
        private = {"_times": knot_times, "_positions": knot_positions, "_limits": limits, "_position_bounds": position_bounds}
        if sources is not None:
            private["_limit_sources"] = sources
        if pending:
            private["_robot_pending"] = True
        _object_setattr(self, "__pydantic_private__", private)
        return dof
