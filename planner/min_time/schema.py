"""Request model of ``min_time`` / POST /v1/min-time: a plan body (any family) with limits, plus options.

One subclass per plan family adds the min-time fields, discriminated by ``method`` like ``PlanProblem``,
so the family validators run unchanged and extra fields stay forbidden. ``limits`` is required.

Of the output options (``planner.formats.OutputOptions``), ``samples`` / ``sample_period`` set the sample instants of
``include_samples`` and ``joint_names`` names the joints of the min-time figure; the ones that shape only a plan's
response (``PLAN_ONLY_FIELDS``: ``duration_rounding``, ``basis``, ``profile_format``) are refused with a 422 naming the
field and POST /v1/plan, where they apply. ``time_scaling`` is accepted: every method starts from the plan on the given
times and the uniform scaling is always computed.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, TypeAdapter, create_model, model_validator
from pydantic.json_schema import SkipJsonSchema
from pydantic_core import PydanticCustomError

from ..caps import CAPS
from ..families import FAMILIES
from ..formats import OUTPUT_FIELDS
from ..limits import QUANTITIES
from ..schema import Limits
from ..validation import validate
from .methods import METHODS

MinTimeMethodName = Literal[tuple(METHODS)]
"""The minimum-time methods' names (the registry ``planner.min_time.methods.METHODS``)."""
MAX_INCLUDED_SAMPLES = CAPS.max_min_time_included_samples
"""Sample instants per method when include_samples is set (4 methods x 4 quantities x dof values each)."""


class _MinTimeBase(BaseModel):
    """The rules of the fields a min-time request adds to a plan body (the fields: ``_MinTimeFields``)."""

    model_config = ConfigDict(extra="forbid")

    @property
    def method_list(self) -> list[str]:
        return list(self.methods) if self.methods is not None else list(METHODS)

    @model_validator(mode="after")
    def _validate_min_time(self):
        if self.methods is not None and len(set(self.methods)) != len(self.methods):
            seen = [m for i, m in enumerate(self.methods) if m in self.methods[:i]]
            raise PydanticCustomError("methods", f"methods lists '{seen[0]}' twice; name each method once")
        if self.robot is None and (self.limits is None or all(getattr(self.limits, q) is None for q in QUANTITIES)):
            raise PydanticCustomError("limits", "limits needs at least one of velocity, acceleration or jerk (or give a robot that has them)")
        if self.include_samples and self.samples is not None and self.samples > MAX_INCLUDED_SAMPLES:
            raise PydanticCustomError("cap", f"samples {self.samples} is above the cap {MAX_INCLUDED_SAMPLES} per method when include_samples is set")
        return self


_MinTimeFields = create_model(
    "_MinTimeFields",
    __base__=_MinTimeBase,
    __doc__="Fields that a min-time request adds to a plan body: the methods to run and one options field per method.",
    methods=(
        Annotated[list[MinTimeMethodName], Field(min_length=1, max_length=len(METHODS))] | None,
        Field(None, description="Methods to run (default all), answered in this order."),
    ),
    **{
        name: (method.Options, Field(default_factory=method.Options, description=f"{name}: {method.summary}."))
        for name, method in METHODS.items()
        if method.Options is not None
    },
    include_samples=(
        Annotated[bool, Strict()],
        Field(False, description=f"Return each method's sampled profile (samples or sample_period, at most {MAX_INCLUDED_SAMPLES} instants)."),
    ),
)


@model_validator(mode="after")
def _limits_for_every_joint(self):
    """After the family's validator (which merges a robot's limits in): at least one limit applies, and each
    applies to every joint (a robot joint without one gives inf, which no method can use). A pending URDF robot
    (``Problem.robot_pending``) is checked where the body is validated again, in a solver worker."""
    if self.robot_pending:
        return self
    if not self.limit_arrays:
        raise PydanticCustomError("limits", "the robot gives no velocity, acceleration or jerk limit; give limits with at least one of them")
    for quantity, values in self.limit_arrays.items():
        joints = [j for j, value in enumerate(values) if not math.isfinite(value)]
        if joints:
            raise PydanticCustomError(
                "limits", f"the robot gives no {quantity} limit for joint(s) {joints}; give limits.{quantity} for every joint in the body"
            )
    return self


_LIMITS = Field(
    None, description="Joint limits the motion must respect: required, unless the robot gives them (the body's override it per quantity)."
)

PLAN_ONLY_FIELDS = ("duration_rounding", "basis", "profile_format")
"""Output options that shape only a plan's response (its duration's rounding, coefficients and samples' layout): a
min-time request refuses them, naming POST /v1/plan (``_plan_only``)."""


def _plan_only(name: str) -> tuple:
    """The field ``name`` of a min-time model: absent, its plan default (which nothing here reads); given, a 422 that names
    it and where it applies. Left out of the JSON schema."""

    def refuse(value):
        raise PydanticCustomError(
            "plan_only", f"{name} shapes a plan's response: it applies to POST /v1/plan (planner.plan), not to a min-time request; leave it out"
        )

    return SkipJsonSchema[Annotated[object, BeforeValidator(refuse)]], Field(OUTPUT_FIELDS[name].default)


def _min_time_model(family) -> type[BaseModel]:
    """A family's plan model with the min-time fields and ``limits`` required (e.g. CubicSplineMinTime)."""
    model = family.request_model
    return create_model(
        model.__name__.removesuffix("Problem") + "MinTime",
        __base__=(model, _MinTimeFields),
        __doc__=f"A {family.name} plan body with limits (required), compared across the minimum-time methods.",
        __module__=__name__,
        limits=(Limits | None, _LIMITS),
        **{name: _plan_only(name) for name in PLAN_ONLY_FIELDS},
        __validators__={"_limits_for_every_joint": _limits_for_every_joint},
    )


MIN_TIME_MODELS = {name: _min_time_model(family) for name, family in FAMILIES.items()}
"""{method: its min-time request model}."""
globals().update({model.__name__: model for model in MIN_TIME_MODELS.values()})  # module attributes: pickled by name to the workers
MinTimeRequest = Annotated[Union[tuple(MIN_TIME_MODELS.values())], Field(discriminator="method")]  # noqa: UP007 (a union built from the registry)
MIN_TIME_FIELDS = frozenset(_MinTimeFields.model_fields)
"""The fields a min-time request adds to a plan body (a plan body given one is told where it belongs: planner.messages)."""
MIN_TIME_REQUEST = "a min-time request (POST /v1/min-time, planner.min_time)"
"""What the messages call this request."""
_ADAPTER = TypeAdapter(MinTimeRequest)


def parse_min_time(body: dict):
    """Validate a min-time body; raises InvalidProblem naming every broken field and rule."""
    return validate(_ADAPTER, body)
