"""The JSON of a ``Plan``: the one serializer of the POST /v1/plan contract.

``response(plan, lists)`` builds the response dict: coefficients in the problem's basis, knot states, exact
peaks, samples (columns, or ROS 2 JointTrajectory points), the exact position extremes (with position limits),
the limit check, the time scaling, the duration rounding (with ``duration_rounding``), the solver and, for a
body with a ``robot``, the task space (``task_space``: forward kinematics at the sample instants and the
singularity report). The first and last samples and knots hold the body's own boundary values exactly
(``planner.plan.exact_states``). ``csv_text(samples, joint_names)`` is the CSV of column samples. With ``lists``
every number is a plain Python float or int (``planner.plan``); without, the large fields are numpy arrays
(the service serializes them with orjson). Both carry the same numbers, bit for bit.
"""

from __future__ import annotations

import gc

import numpy as np
import orjson

from .analysis import LimitsCheck, PositionRange, TimeScaling, check_coefficients
from .sampling import sample_times
from .trajectory import PiecewisePolynomial


def orjson_default(value):
    """What orjson does not take directly, for ``orjson.dumps(..., default=orjson_default,
    option=orjson.OPT_SERIALIZE_NUMPY)``: non-contiguous arrays (coefficient slices), numpy scalars."""
    if isinstance(value, np.ndarray):
        return np.ascontiguousarray(value)
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot serialize {type(value).__name__}")


def response(plan, lists: bool = True, release: bool = False) -> dict:
    """The response of a Plan (planner.plan.Plan). release: the caller keeps no use for the plan's trajectory,
    so its derivative table (the largest array) is freed before any list is built."""
    problem, trajectory = plan.problem, plan.trajectory
    peak, knots = plan.peak_table, plan.knot_states
    arrays = evaluate(trajectory, problem)
    exact_ends(arrays[4], knots, plan.exact_knot_states)
    robot = plan.robot
    if robot is not None:  # the task path by forward kinematics at the sample instants, and its singularities
        from .task.forward import forward_report

        task_space = to_json_types(forward_report(trajectory, robot, arrays[3]))
    if release:
        trajectory.release_derivatives()
    with paused_gc():
        body = describe(problem, arrays, peak, knots, lists)
    if problem.position_bounds is not None:  # one more root pass (quartics for quintics): only where positions are bounded
        body["position_extremes"] = position_extremes_json(plan.position_range)
    body["limits_check"] = limits_check_json(plan.limits_check, problem.limit_sources)
    body["time_scaling"] = time_scaling_json(plan.time_scaling)
    if plan.duration_rounding is not None:
        body["duration_rounding"] = duration_rounding_json(plan.duration_rounding)
    body["solver"] = plan.solver
    if robot is not None:
        body["task_space"] = task_space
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
    for sample, knot in ((0, 0), (-1, -1)):
        given = exact[:, knot]
        sampled[:3, sample][given] = knots[:, knot][given]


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


def evaluate(trajectory: PiecewisePolynomial, problem) -> tuple:
    """The arrays of a response: breaks (m+1,), coefficients (m, dof, n) in the problem's basis, the
    segments' degrees (a list, or None when all are n - 1), sample times (T,) and samples (4, T, dof) of
    position to jerk. Raises SolverFailure when a coefficient would not be finite (see check_coefficients;
    the derivatives are checked by the caller, check_derivatives)."""
    coefficients = trajectory.coefficients_in(problem.basis)
    check_coefficients(coefficients, problem.basis)
    degrees = trajectory.degrees.tolist() if trajectory.mixed_degrees else None
    times = sample_times(problem, trajectory.start_time, trajectory.end_time)
    return trajectory.breaks, coefficients, degrees, times, trajectory.sample(times, 4)


def describe(problem, arrays: tuple, peak: dict, knots: np.ndarray, lists: bool = False) -> dict:
    """The response body: coefficients, knots, peaks and samples in the problem's basis and profile format.

    arrays: as from evaluate; peak: as from analysis.peaks; knots: (3, m+1, dof) position/velocity/
    acceleration at the breaks; lists: plain lists instead of numpy arrays (JSON without numpy support)."""
    breaks, coefficients, degrees, times, sampled = arrays
    bounds = breaks.tolist()
    m, dof, width = coefficients.shape
    if lists:
        coefficients = coefficients.tolist()
    if degrees is None:
        degrees = [width - 1] * m
        per_segment = list(coefficients)  # one per segment (views of an array)
    else:  # mixed degrees (4-3-4): trim the zero padding
        per_segment = [[row[: d + 1] for row in c] if lists else c[:, : d + 1] for c, d in zip(coefficients, degrees)]
    segments = [
        {"start_time": bounds[i], "end_time": bounds[i + 1], "degree": d, "coefficients": c} for i, (d, c) in enumerate(zip(degrees, per_segment))
    ]
    if problem.profile_format in ("ros", "ros2"):
        samples = ros_points(times, sampled, bounds[0], problem.joint_names or [f"joint_{j}" for j in range(dof)])
    else:
        samples = {"time": times, "position": sampled[0], "velocity": sampled[1], "acceleration": sampled[2], "jerk": sampled[3]}
        if lists:
            samples = {k: v.tolist() for k, v in samples.items()}
    if lists:
        knots = knots.tolist()
        breaks = bounds
    return {
        "method": problem.method,
        "dof": dof,
        "duration": bounds[-1] - bounds[0],
        "breaks": breaks,
        "basis": problem.basis,
        "segments": segments,
        "knots": {"time": breaks, "position": knots[0], "velocity": knots[1], "acceleration": knots[2]},
        "peaks": {q: [{"joint": j, "value": v, "time": t} for j, (v, t) in enumerate(zip(value, at))] for q, (value, at) in peak.items()},
        "samples": samples,
    }


def ros_points(times: np.ndarray, sampled: np.ndarray, start: float, joint_names: list[str]) -> dict:
    """Samples as trajectory_msgs/msg/JointTrajectory JSON: joint_names and points {positions, velocities,
    accelerations, time_from_start {sec, nanosec}} (builtin_interfaces/msg/Duration: the time from the start
    rounded to the nanosecond, nanosec in [0, 1e9)).

    times: (T,) [s]; sampled: (>=3, T, dof) position, velocity, acceleration at them."""
    nanoseconds = np.rint((times - start) * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(nanoseconds, 1_000_000_000)
    position, velocity, acceleration = sampled[0].tolist(), sampled[1].tolist(), sampled[2].tolist()
    sec, nanosec = sec.tolist(), nanosec.tolist()
    return {
        "joint_names": list(joint_names),
        "points": [
            {
                "positions": position[i],
                "velocities": velocity[i],
                "accelerations": acceleration[i],
                "time_from_start": {"sec": sec[i], "nanosec": nanosec[i]},
            }
            for i in range(times.size)
        ],
    }


def csv_text(samples: dict, joint_names: list[str]) -> str:
    """Column samples of a response (``response(plan)["samples"]`` with profile_format "columns", or its JSON
    parsed back) as CSV: a header ``time [s]`` then ``<joint> position``, ``<joint> velocity``, ``<joint>
    acceleration`` per joint (the body's units, per s and per s^2), one row per sample instant, each number
    its shortest round-trip decimal, the same text as in the JSON (parsing gives back the JSON's floats bit for
    bit), CRLF line ends (RFC 4180). A header cell a spreadsheet would run as a formula (a name starting with =, +,
    -, @, ...) is written with a leading ' (``_csv_field``).
    joint_names: one per joint (the body's, else joint_0, joint_1, ...)."""
    header = ["time [s]"] + [f"{name} {quantity}" for name in joint_names for quantity in ("position", "velocity", "acceleration")]
    time = np.asarray(samples["time"], dtype=float)
    table = np.empty((time.size, 1 + 3 * len(joint_names)))
    table[:, 0] = time
    for k, quantity in enumerate(("position", "velocity", "acceleration")):
        table[:, 1 + k :: 3] = np.asarray(samples[quantity], dtype=float).reshape(time.size, len(joint_names))
    rows = orjson.dumps(table, option=orjson.OPT_SERIALIZE_NUMPY)  # [[...],[...]]: each float's shortest round-trip text, as the JSON's
    return ",".join(_csv_field(name) for name in header) + "\r\n" + rows[2:-2].replace(b"],[", b"\r\n").decode("ascii") + "\r\n"


FORMULA_STARTS = frozenset("=+-@\t\r\n\uff1d\uff0b\uff0d\uff20'")
"""First characters that make a spreadsheet read a cell as a formula (OWASP's CSV injection list: = + - @, tab, CR,
LF, and their full-width forms), and the apostrophe that escapes them: a cell starting with one gets a leading '."""


def _csv_field(text: str) -> str:
    """A header field: prefixed with ' when a spreadsheet would run it as a formula (FORMULA_STARTS; a name
    that starts with ' gets one more, so no two names give one cell), then quoted when it holds a comma, quote
    or line break (RFC 4180)."""
    if text[:1] in FORMULA_STARTS:
        text = "'" + text
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text
