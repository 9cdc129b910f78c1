"""Request model of ``min_time`` / POST /v1/min-time: a plan body (any family) with limits, plus options.

One subclass per plan family adds the min-time fields, discriminated by ``method`` like ``PlanProblem``,
so the family validators run unchanged and extra fields stay forbidden. ``limits`` is required.

Plan fields that shape the plan response only (``basis``, ``time_scaling``, ``profile_format``,
``joint_names``) are accepted and ignored: every method starts from the plan on the given times.
``samples`` / ``sample_period`` set the sample instants of ``include_samples``.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict, TypeAdapter, model_validator
from pydantic_core import PydanticCustomError

from ..caps import CAPS
from ..plan import validate
from ..schema import CubicSplineProblem, FourThreeFourProblem, Limits, QuinticProblem, StrictInt, ViaPointsProblem

METHODS = ("uniform_scaling", "toppra", "ruckig", "optimized_durations")
MethodName = Literal["uniform_scaling", "toppra", "ruckig", "optimized_durations"]

DEFAULT_GRIDPOINTS = 1000
"""Seed 001: 100 / 500 / 1000 intervals give 3.7 / 0.8 / 0.4 % above the exact optimum, at ~17 us each."""
MAX_GRIDPOINTS = CAPS.max_toppra_gridpoints
MAX_INCLUDED_SAMPLES = CAPS.max_min_time_included_samples
"""Sample instants per method when include_samples is set (4 methods x 4 quantities x dof values each)."""
MAX_WALL_TIME_S = CAPS.max_optimized_durations_wall_time_s


class ToppraOptions(BaseModel):
    """TOPP-RA options."""

    model_config = ConfigDict(extra="forbid")
    gridpoints: StrictInt = Field(
        DEFAULT_GRIDPOINTS,
        ge=10,
        le=MAX_GRIDPOINTS,
        description="Number N of path grid intervals (N + 1 grid points, toppra's stages), evenly spaced in the plan's time.",
    )


class RuckigOptions(BaseModel):
    """Ruckig options."""

    model_config = ConfigDict(extra="forbid")
    mode: Literal["state_to_state", "per_segment"] | None = Field(
        None,
        description="state_to_state: start state to goal state directly; per_segment: through every planned knot with the "
        "plan's knot velocities and accelerations as targets. Default: state_to_state for quintic, per_segment otherwise.",
    )


class OptimizedDurationsOptions(BaseModel):
    """Options of the segment-duration optimization."""

    model_config = ConfigDict(extra="forbid")
    max_iterations: StrictInt = Field(200, ge=1, le=2000, description="Re-planning rounds at most.")
    max_wall_time_s: Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=MAX_WALL_TIME_S)] = Field(
        5.0, description="Wall-time budget in s (the best feasible breaks so far are returned)."
    )


class _MinTimeFields(BaseModel):
    """Fields that a min-time request adds to a plan body."""

    model_config = ConfigDict(extra="forbid")
    methods: Annotated[list[MethodName], Field(min_length=1, max_length=len(METHODS))] | None = Field(
        None, description="Methods to run (default all), answered in this order."
    )
    toppra: ToppraOptions = Field(default_factory=ToppraOptions)
    ruckig: RuckigOptions = Field(default_factory=RuckigOptions)
    optimized_durations: OptimizedDurationsOptions = Field(default_factory=OptimizedDurationsOptions)
    include_samples: Annotated[bool, Strict()] = Field(
        False, description=f"Return each method's sampled profile (samples or sample_period, at most {MAX_INCLUDED_SAMPLES} instants)."
    )

    @property
    def method_list(self) -> list[str]:
        return list(self.methods) if self.methods is not None else list(METHODS)

    @property
    def ruckig_mode(self) -> str:
        return self.ruckig.mode or ("state_to_state" if self.method == "quintic" else "per_segment")

    @model_validator(mode="after")
    def _validate_min_time(self):
        if self.methods is not None and len(set(self.methods)) != len(self.methods):
            seen = [m for i, m in enumerate(self.methods) if m in self.methods[:i]]
            raise PydanticCustomError("methods", f"methods lists '{seen[0]}' twice; name each method once")
        if self.limits is None or all(getattr(self.limits, q) is None for q in ("velocity", "acceleration", "jerk")):
            raise PydanticCustomError("limits", "limits needs at least one of velocity, acceleration or jerk")
        if self.include_samples and self.samples is not None and self.samples > MAX_INCLUDED_SAMPLES:
            raise PydanticCustomError(
                "cap", f"samples {self.samples} is above the cap {MAX_INCLUDED_SAMPLES} per method when include_samples is set"
            )
        return self


_LIMITS = Field(description="Joint limits the motion must respect (required).")


class FourThreeFourMinTime(FourThreeFourProblem, _MinTimeFields):
    """4-3-4 plan body with limits, compared across the minimum-time methods."""

    limits: Limits = _LIMITS


class CubicSplineMinTime(CubicSplineProblem, _MinTimeFields):
    """Cubic-spline plan body with limits, compared across the minimum-time methods."""

    limits: Limits = _LIMITS


class QuinticMinTime(QuinticProblem, _MinTimeFields):
    """Quintic plan body with limits, compared across the minimum-time methods."""

    limits: Limits = _LIMITS


class ViaPointsMinTime(ViaPointsProblem, _MinTimeFields):
    """Via-points plan body with limits, compared across the minimum-time methods."""

    limits: Limits = _LIMITS


MinTimeRequest = Annotated[
    Union[FourThreeFourMinTime, CubicSplineMinTime, QuinticMinTime, ViaPointsMinTime],
    Field(discriminator="method"),
]
MIN_TIME_FIELDS = frozenset(_MinTimeFields.model_fields)
_ADAPTER = TypeAdapter(MinTimeRequest)


def parse_min_time(body: dict):
    """Validate a min-time body; raises InvalidProblem naming every broken field and rule."""
    return validate(_ADAPTER, body)
