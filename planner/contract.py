"""The JSON of a ``Plan``: the one serializer of the POST /v1/plan contract.

``response(plan, fields, lists)`` builds the response dict, or only the keys in ``fields``: coefficients in the
problem's basis, knot states, exact peaks, samples (columns, or ROS 2 JointTrajectory points), the exact position
extremes (with position limits), the limit check, the time scaling, the duration rounding (with
``duration_rounding``) and the solver (one builder per key, BUILDERS; ``planner.task.forward.plan_response`` adds
``task_space`` for a body with a ``robot``). The first and last samples and knots hold the body's own boundary values exactly
(``planner.plan.exact_states``); the samples' layout is the problem's ``profile_format`` (``planner.formats``). With ``lists``
every number is a plain Python float or int (``planner.plan``); without, the large fields are numpy arrays
(the service serializes them with orjson). Both carry the same numbers, bit for bit.
"""

from __future__ import annotations

import gc
from typing import NamedTuple

import numpy as np

from .analysis import LimitsCheck, PositionRange, TimeScaling, check_coefficients
from .compiled import compiled
from .formats import PROFILE_FORMATS, joint_names
from .sampling import sample_times
from .trajectory import PiecewisePolynomial

SAMPLED_KEYS = frozenset(("samples",))
"""Keys that need the trajectory evaluated at the sample instants (the others come from its breaks, coefficients and
the Plan's analysis)."""


def response(plan, fields: tuple[str, ...] | None = None, lists: bool = True, release: bool = False) -> dict:
    """The response of a Plan (planner.plan.Plan): every key of RESPONSE_KEYS that applies, or, with ``fields``,
    only those of them (in the order given; a key this module does not build, such as ``task_space``, is left to
    the caller). Either way the same checks run first (finite coefficients in the problem's basis, the sample
    count), so a plan fails exactly when its full response would, and each key holds the same numbers, bit for
    bit. release: the caller keeps no use for the plan's trajectory, so its derivative table (the largest array)
    is freed before any list is built."""
    problem, trajectory = plan.problem, plan.trajectory
    keys = RESPONSE_KEYS if fields is None else tuple(key for key in fields if key in BUILDERS)
    arrays = evaluate(trajectory, problem, sampled=not SAMPLED_KEYS.isdisjoint(keys))
    if arrays.samples is not None:
        exact_ends(arrays.samples, plan.knot_states, plan.exact_knot_states)
    if "peaks" in keys or "limits_check" in keys:
        plan.peak_lists  # noqa: B018 (the roots of the derivatives: found before the derivative table is freed)
    if release:
        trajectory.release_derivatives()
    parts = ResponseParts(plan, arrays, lists)
    body = {}
    with paused_gc():
        for key in keys:
            value = BUILDERS[key](parts)
            if value is not ABSENT:
                body[key] = value
    return body


def to_json_types(value):
    """numpy arrays and scalars to lists and floats, recursively."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: to_json_types(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json_types(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def position_extremes_json(extremes: PositionRange) -> list[dict]:
    """[{joint, min, min_time, max, max_time}] per joint: the exact position extremes and their instants [s]."""
    return [
        {"joint": j, "min": low, "min_time": at_low, "max": high, "max_time": at_high}
        for j, (low, at_low, high, at_high) in enumerate(
            zip(extremes.minimum.tolist(), extremes.minimum_time.tolist(), extremes.maximum.tolist(), extremes.maximum_time.tolist())
        )
    ]


def limits_check_json(check: LimitsCheck | None, sources: dict[str, str] | None = None) -> dict | None:
    """{satisfied, violations} and, for a problem with a robot, sources {quantity: "body" | "robot"}: where each
    limit that applies comes from."""
    if check is None:
        return None
    body = {
        "satisfied": check.satisfied,
        "violations": [{"joint": v.joint, "quantity": v.quantity, "peak": v.peak, "limit": v.limit, "time": v.time} for v in check.violations],
    }
    if sources is not None:
        body["sources"] = dict(sources)
    return body


def time_scaling_json(scaling: TimeScaling | None) -> dict | None:
    if scaling is None:
        return None
    binding = scaling.binding
    return {
        "factor": scaling.factor,
        "duration": scaling.duration,
        "binding": None
        if binding is None
        else {"joint": binding.joint, "quantity": binding.quantity, "time": binding.time, "scaled_time": binding.scaled_time},
        "applied": scaling.applied,
        "notes": scaling.notes,
    }


def duration_rounding_json(rounding) -> dict:
    """{factor, duration, period, periods, unrounded_duration, notes} of a planner.plan.DurationRounding."""
    return {
        "factor": rounding.factor,
        "duration": rounding.duration,
        "period": rounding.period,
        "periods": rounding.periods,
        "unrounded_duration": rounding.unrounded_duration,
        "notes": list(rounding.notes),
    }


def exact_ends(sampled: np.ndarray, knots: np.ndarray, exact: np.ndarray) -> None:
    """Write the body's exact values into the first and last samples (in place): sampled (>=3, T, dof)
    position, velocity, acceleration (jerk untouched) at instants that start at the first break and end at
    the last; knots, exact: (3, m+1, dof) knot states and where they are the body's own values."""
    _write_ends(sampled, knots, exact)


@compiled
def _write_ends(sampled, knots, exact):
    """exact_ends in one compiled pass (two masked numpy copies cost more at a few joints)."""
    last, final = sampled.shape[1] - 1, knots.shape[1] - 1
    for r in range(3):
        for j in range(sampled.shape[2]):
            if exact[r, 0, j]:
                sampled[r, 0, j] = knots[r, 0, j]
            if exact[r, final, j]:
                sampled[r, last, j] = knots[r, final, j]
    return None


class paused_gc:
    """Pause the cyclic garbage collector while building large lists of lists (no cycles are made);
    for a 10k-knot response its repeated young-generation passes cost more than the building itself.
    A class, not a generator context manager: this runs on every request."""

    def __enter__(self) -> None:
        self.enabled = gc.isenabled()
        gc.disable()

    def __exit__(self, *_) -> None:
        if self.enabled:
            gc.enable()


class ResponseArrays(NamedTuple):
    """What a response is built from: breaks (m+1,) [s]; coefficients (m, dof, n) in the problem's basis;
    degrees: a list per segment, or None when all are n - 1; times (T,) the sample instants [s]; samples
    (4, T, dof) position to jerk at them, or None when no key needs them. (A NamedTuple: built on every plan.)"""

    breaks: np.ndarray
    coefficients: np.ndarray
    degrees: list[int] | None
    times: np.ndarray
    samples: np.ndarray | None


def evaluate(trajectory: PiecewisePolynomial, problem, sampled: bool = True) -> ResponseArrays:
    """The arrays of a response (sampled: evaluate the samples too). Raises SolverFailure when a coefficient
    would not be finite (see check_coefficients; the derivatives are checked by the caller, check_derivatives)
    and InvalidProblem beyond the sample cap (planner.sampling.sample_times)."""
    coefficients = trajectory.coefficients_in(problem.basis)
    check_coefficients(coefficients, problem.basis)
    degrees = trajectory.degrees.tolist() if trajectory.mixed_degrees else None
    times = sample_times(problem, trajectory.start_time, trajectory.end_time)
    return ResponseArrays(trajectory.breaks, coefficients, degrees, times, trajectory.sample(times, 4) if sampled else None)


class ResponseParts:
    """One response's inputs, each list built once: plan (planner.plan.Plan), arrays (ResponseArrays), lists:
    plain lists instead of numpy arrays (JSON without numpy support); bounds: the breaks as a list of floats [s] (every
    response reads them: duration, segments, samples), breaks: the same as the response gives them; dof."""

    def __init__(self, plan, arrays: ResponseArrays, lists: bool):
        self.plan, self.problem, self.arrays, self.lists = plan, plan.problem, arrays, lists
        self.bounds = arrays.breaks.tolist()
        self.breaks = self.bounds if lists else arrays.breaks
        self.dof = arrays.coefficients.shape[1]


ABSENT = object()
"""A builder's answer for a key the response leaves out (position_extremes without position limits,
duration_rounding without rounding)."""


def segments_json(parts: ResponseParts) -> list[dict]:
    """[{start_time, end_time, degree, coefficients (dof, degree + 1)}] per segment, in the problem's basis."""
    bounds, coefficients, degrees = parts.bounds, parts.arrays.coefficients, parts.arrays.degrees
    m, _, width = coefficients.shape
    if parts.lists:
        coefficients = coefficients.tolist()
    if degrees is None:
        degrees = [width - 1] * m
        per_segment = list(coefficients)  # one per segment (views of an array)
    else:  # mixed degrees (4-3-4): trim the zero padding
        per_segment = [[row[: d + 1] for row in c] if parts.lists else c[:, : d + 1] for c, d in zip(coefficients, degrees)]
    return [
        {"start_time": bounds[i], "end_time": bounds[i + 1], "degree": d, "coefficients": c} for i, (d, c) in enumerate(zip(degrees, per_segment))
    ]


def knots_json(parts: ResponseParts) -> dict:
    """{time (m+1,), position, velocity, acceleration (m+1, dof)}: the knot states, the body's values exact."""
    knots = parts.plan.knot_states
    if parts.lists:
        knots = knots.tolist()
    return {"time": parts.breaks, "position": knots[0], "velocity": knots[1], "acceleration": knots[2]}


def peaks_json(peak: dict) -> dict:
    """{quantity: [{joint, value, time}] per joint} of {quantity: (signed values, instants)} (planner.analysis.peaks)."""
    return {q: [{"joint": j, "value": v, "time": t} for j, (v, t) in enumerate(zip(value, at))] for q, (value, at) in peak.items()}


def samples_json(parts: ResponseParts) -> dict:
    """The samples in the problem's profile format (planner.formats.PROFILE_FORMATS): columns {time (T,), position,
    velocity, acceleration, jerk (T, dof)}, or ROS 2 JointTrajectory points."""
    problem = parts.problem  # its flat output fields (problem.output's), read without building that view on every plan
    layout = PROFILE_FORMATS[problem.profile_format]
    return layout.encode(parts.arrays.times, parts.arrays.samples, parts.bounds[0], joint_names(problem.joint_names, parts.dof), parts.lists)


BUILDERS = {
    "method": lambda parts: parts.problem.method,
    "dof": lambda parts: parts.dof,
    "duration": lambda parts: parts.bounds[-1] - parts.bounds[0],
    "breaks": lambda parts: parts.breaks,
    "basis": lambda parts: parts.problem.basis,
    "segments": segments_json,
    "knots": knots_json,
    "peaks": lambda parts: peaks_json(parts.plan.peak_lists),
    "samples": samples_json,
    "position_extremes": lambda parts: ABSENT if parts.problem.position_bounds is None else position_extremes_json(parts.plan.position_range),
    "limits_check": lambda parts: limits_check_json(parts.plan.limits_check, parts.problem.limit_sources),
    "time_scaling": lambda parts: time_scaling_json(parts.plan.time_scaling),
    "duration_rounding": lambda parts: ABSENT if parts.plan.duration_rounding is None else duration_rounding_json(parts.plan.duration_rounding),
    "solver": lambda parts: parts.plan.solver,
}
"""{key: parts -> its JSON (or ABSENT)}, in the response's order."""

RESPONSE_KEYS = tuple(BUILDERS)
"""The top-level keys of a plan's response, in their order (``position_extremes`` only with position limits,
``duration_rounding`` only with ``duration_rounding``; ``task_space`` is added by planner.task.forward)."""
