"""The value types of the request models: finite numbers, joint values (one number for every joint, or one per
joint), and the helpers that check and shape them (``rule_error``, ``joint_rows``, ``broadcast``, ``check_times``).
Robot specs (``planner.robots.schema``), the request schema (``planner.schema``) and the families' models share them.

Numbers are strict (no strings or booleans), finite and within ``CAPS.max_abs_value``; a joint-valued field is a
number for one joint (or for every joint) or a list of ``dof`` numbers; times are in seconds.
"""

from __future__ import annotations

import math
from operator import sub
from typing import Annotated, Any

import numpy as np
from pydantic import AllowInfNan, Discriminator, Field, Strict, Tag
from pydantic_core import PydanticCustomError

from .caps import CAPS

Number = Annotated[
    float,
    Strict(),
    AllowInfNan(False),
    Field(ge=-CAPS.max_abs_value, le=CAPS.max_abs_value, description="A finite number (not a string or boolean)."),
]
PositiveNumber = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=CAPS.max_abs_value, description="A finite number > 0.")]


def _number_or_list(value: Any) -> str:
    return "list" if isinstance(value, list) else "number"


JointVector = Annotated[list[Number], Field(min_length=1, max_length=CAPS.max_joints)]
JointValues = Annotated[
    Annotated[Number, Tag("number")] | Annotated[JointVector, Tag("list")],
    Discriminator(_number_or_list),
    Field(description="One number for one joint (or for every joint), or a list with one number per joint."),
]
PositiveJointValues = Annotated[
    Annotated[PositiveNumber, Tag("number")] | Annotated[list[PositiveNumber], Field(min_length=1, max_length=CAPS.max_joints), Tag("list")],
    Discriminator(_number_or_list),
]
StrictInt = Annotated[int, Strict()]


def rule_error(kind: str, message: str) -> PydanticCustomError:
    """A validation error of a cross-field rule: kind is its machine-readable type, message names the field and the rule."""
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
        return rule_error(
            "joint_count", f"{field}: entries mix numbers and lists ({field}[0] and {field}[{first}]); use lists of one value per joint everywhere"
        )
    dof = len(entries[0])
    i, e = next((i, e) for i, e in enumerate(entries) if len(e) != dof)
    return rule_error("joint_count", f"{field}[{i}] has {len(e)} joint values but {field}[0] has {dof}; every entry needs one value per joint")


def check_joint_count(field: str, value: Any, dof: int) -> None:
    """A joint-valued field must be a number or a list of dof numbers."""
    if isinstance(value, list) and len(value) != dof:
        raise rule_error("joint_count", f"{field} has {len(value)} joint values but the problem has {dof} joints")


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
            raise rule_error(
                "times_order", f"times must be strictly increasing: times[{i + 1}]={float(times[i + 1])!r} <= times[{i}]={float(times[i])!r}"
            )
        i = next(i for i, step in enumerate(steps) if step < shortest)
        raise rule_error(
            "times_spacing",
            f"times[{i + 1}]-times[{i}]={float(steps[i])!r} is too close: every interval must be at least "
            f"{CAPS.min_interval_fraction:g} of the duration {float(duration)!r}",
        )
    return array
