"""Caps that bound every request in memory and time: one settings object, configurable by environment.

Each cap is read from ``PLANNER_<FIELD>`` in upper case, for example ``PLANNER_MAX_KNOTS=20000``
(pydantic-settings); a value that does not parse fails with a message naming the variable. ``CAPS`` is read
once, at import: the request models take their bounds from it. ``EnvironmentSettings`` is the base of these
caps and of the service's settings (``api.settings.Settings``): one prefix, one boolean rule, one error format.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, ValidationError, ValidationInfo, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict, SettingsError

ENV_PREFIX = "PLANNER_"
BOOLEAN_WORDS = {"1": True, "true": True, "yes": True, "on": True, "0": False, "false": False, "no": False, "off": False}
"""The spellings a boolean variable accepts (case and surrounding blanks ignored)."""
RULES = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}
"""pydantic's bound errors -> (the bound's key in the error context, the rule as the message says it)."""


def env_name(field: str) -> str:
    """The environment variable of a setting: ``max_knots`` -> ``PLANNER_MAX_KNOTS``."""
    return f"{ENV_PREFIX}{field.upper()}"


def parse_bool(raw: str) -> bool:
    """1/0, true/false, yes/no, on/off (any case); anything else is a ValueError that lists them."""
    try:
        return BOOLEAN_WORDS[raw.strip().lower()]
    except KeyError:
        raise ValueError(f"expected a boolean (1/0, true/false, yes/no, on/off), got {raw!r}") from None


def _message(error: dict) -> str:
    """One pydantic error as the operator reads it: the variable, the rule broken, the value given."""
    name = env_name(str(error["loc"][0])) if error["loc"] else ENV_PREFIX + "*"
    if error["type"] in RULES:
        key, rule = RULES[error["type"]]
        bound = error["ctx"][key]
        return f"{name} must be {rule} {bound:g}, got {error['input']!r}"
    if error["type"] == "value_error":
        return f"{name}: {error['ctx']['error']}"
    return f"{name}: {error['msg'][:1].lower()}{error['msg'][1:]}, got {error['input']!r}"


class EnvironmentSettings(BaseSettings):
    """Settings read from ``PLANNER_*`` environment variables (keyword arguments take precedence); frozen.

    A field's ``Field(description=...)`` is its documentation: ``GET /v1/limits`` and the docs' table show it.
    A bad value raises ``SettingsError`` (a ValueError) naming each variable and the rule it breaks."""

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, frozen=True, extra="forbid")

    def __init__(self, **values: Any) -> None:
        try:
            super().__init__(**values)
        except ValidationError as error:
            raise SettingsError("; ".join(_message(e) for e in error.errors(include_url=False))) from None

    @field_validator("*", mode="before")
    @classmethod
    def _booleans_as_words(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, str) and cls.model_fields[info.field_name].annotation is bool:
            return parse_bool(value)
        return value

    @classmethod
    def descriptions(cls) -> dict[str, str]:
        """{field: its description}, for the service's table of limits."""
        return {name: field.description or "" for name, field in cls.model_fields.items()}


class Caps(EnvironmentSettings):
    max_knots: int = Field(100_000, description="Knots (times) in one problem.")
    max_joints: int = Field(64, description="Joints (degrees of freedom) in one problem.")
    max_knots_x_joints: int = Field(1_000_000, description="Knots times joints: bounds the coefficient output.")
    max_samples: int = Field(100_000, description="Sample instants in one response.")
    max_sample_values: int = Field(2_000_000, description="Sample instants times joints.")
    max_qp_knots: int = Field(2_000, description="Knots of a via_points problem solved with enforce_limits (an inequality QP).")
    min_interval_fraction: float = Field(1e-9, description="Smallest allowed knot interval, as a fraction of the total duration.")
    max_abs_value: float = Field(1e9, description="Largest magnitude accepted for a time, position, velocity, acceleration or limit.")
    qp_max_wall_time_s: float = Field(10.0, description="Wall-time budget of one inequality QP solve (qpOASES CPU time, OSQP time limit).")
    max_toppra_gridpoints: int = Field(20_000, description="Largest ``toppra.gridpoints`` a min-time request may ask for.")
    max_optimized_durations_wall_time_s: float = Field(
        15.0, description="Largest ``optimized_durations.max_wall_time_s`` a min-time request may ask for (default 5 s)."
    )
    max_min_time_included_samples: int = Field(10_000, description="Sample instants per method of a min-time request with ``include_samples``.")
    max_plot_knots: int = Field(5_000, description="Knots in one plotted problem (the figure, not the planner, is the limit).")
    max_urdf_chars: int = Field(1_000_000, ge=1, description="Characters of one URDF robot description (a robot given as {urdf, tip}).")
    max_urdf_links: int = Field(
        1_000,
        ge=1,
        description="Links of one URDF robot description, and its joints (real arms have fewer than 100 links); checked before any parser.",
    )
    max_urdf_depth: int = Field(
        128,
        ge=1,
        le=1_000,
        description="Joints on the longest root-to-leaf path of a URDF, checked before Pinocchio reads it: its parser recurses along "
        "the tree (about 2 kB of stack a joint) and overflows an 8 MB stack near 3,750 joints, a 1 MB thread stack near 480.",
    )
    max_task_samples: int = Field(10_000, ge=2, description="Sample instants of one task plan, and IK samples along its path (each an IK solve).")


CAPS = Caps()
