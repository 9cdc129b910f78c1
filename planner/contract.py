"""The JSON of a ``Plan``: the one serializer of the POST /v1/plan contract.

``response(plan, lists)`` builds the response dict: coefficients in the problem's basis, knot states, exact
peaks, samples (columns or ROS points), the exact position extremes (with position limits), the limit check,
the time scaling, the solver and, for a body with a ``robot``, the task space (``task_space``: forward
kinematics at the sample instants and the singularity report). With ``lists``
every number is a plain Python float or int (``planner.plan``); without, the large fields are numpy arrays
(the service serializes them with orjson). Both carry the same numbers, bit for bit.
"""

from __future__ import annotations

import gc

import numpy as np

from .analysis import LimitsCheck, PositionRange, TimeScaling, check_coefficients
from .sampling import sample_times
from .trajectory import PiecewisePolynomial


def response(plan, lists: bool = True, release: bool = False) -> dict:
    """The response of a Plan (planner.plan.Plan). release: the caller keeps no use for the plan's trajectory,
    so its derivative table (the largest array) is freed before any list is built."""
    problem, trajectory = plan.problem, plan.trajectory
    peak, knots = plan.peak_table, plan.knot_states
    arrays = evaluate(trajectory, problem)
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
    if problem.profile_format == "ros":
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
    """Samples as trajectory_msgs/JointTrajectory: joint_names and points with time_from_start {sec, nanosec}.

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
