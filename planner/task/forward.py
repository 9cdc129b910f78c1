"""The task-space view of any joint motion: forward kinematics at sample instants and the singularity report.

    report = forward_report(plan.trajectory, catalogue_robot("rp-planar"), plan.sample_times)   # seed 003 Ex. 4, Fig. 9
    body = plan_response(plan)          # planner.contract.response(plan) + "task_space" for a plan with a robot

``singularity_report`` is shared with the task planner: the smallest singular value sigma_min of the task
Jacobian along the motion, its instant (refined between samples when the motion can be evaluated anywhere), and
``singular`` events, the runs of instants where sigma_min < threshold (units of J: m and rad per joint unit).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..contract import response, to_json_types
from ..errors import InvalidProblem
from ..sampling import sample_times
from .kinematics import smallest_singular_values

DEFAULT_SINGULAR_THRESHOLD = 1e-3
"""sigma_min(J) below this is reported ``singular``."""


def default_task(robot) -> str:
    """planar (x, y, phi) for a planar robot with 3 or more joints, planar_position (x, y) for a planar 2-joint
    one, else pose."""
    if robot.planar:
        return "planar" if robot.dof >= 3 else "planar_position"
    return "pose"


def singularity_report(times: np.ndarray, sigma: np.ndarray, threshold: float, refine: Callable[[float], float] | None = None) -> dict:
    """{"sigma_min", "time", "threshold", "refined", "events": [{"start_time", "end_time", "minimum", "time"}]}.

    times, sigma: (K,) sampled sigma_min(J); refine: t -> sigma_min at any instant, to locate the minimum between
    the neighbours of the smallest sample (bounded scalar minimization); a minimum below the threshold found there
    is an event even when no sample falls below it."""
    times, sigma = np.asarray(times, dtype=float), np.asarray(sigma, dtype=float)
    best = int(np.argmin(sigma))
    minimum, instant, refined = float(sigma[best]), float(times[best]), False
    if refine is not None and times.size > 1:
        from scipy.optimize import minimize_scalar

        low, high = times[max(best - 1, 0)], times[min(best + 1, times.size - 1)]
        result = minimize_scalar(refine, bounds=(low, high), method="bounded", options={"xatol": 1e-12 * max(1.0, abs(high))})
        if result.success and float(result.fun) < minimum:
            minimum, instant, refined = float(result.fun), float(result.x), True
    low, high = float(times[max(best - 1, 0)]), float(times[min(best + 1, times.size - 1)])
    events = []
    below = np.flatnonzero(sigma < threshold)
    if below.size:
        starts = np.concatenate([[0], np.flatnonzero(np.diff(below) > 1) + 1])
        ends = np.concatenate([starts[1:] - 1, [below.size - 1]])
        for first, last in zip(below[starts], below[ends]):
            k = first + int(np.argmin(sigma[first : last + 1]))
            events.append({"start_time": float(times[first]), "end_time": float(times[last]), "minimum": float(sigma[k]), "time": float(times[k])})
    if refined and minimum < threshold:  # the refined minimum joins the event around it, or is one
        around = [e for e in events if e["start_time"] <= high and e["end_time"] >= low]
        if around:
            around[0].update(minimum=minimum, time=instant)
        else:
            events.append({"start_time": low, "end_time": high, "minimum": minimum, "time": instant})
            events.sort(key=lambda e: e["start_time"])
    return {"sigma_min": minimum, "time": instant, "threshold": float(threshold), "refined": refined, "events": events}


def task_values(robot, task: str, q: np.ndarray) -> dict:
    """{"position" (K, 3) [m], and "angle" (K,) [rad] (planar, unwrapped) or "orientation" (K, 4) quaternions
    [x, y, z, w] (pose, sign continuous)} of the tip at configurations q (K, dof)."""
    positions, angles, quaternions = [], [], []
    previous = None
    for qk in q:
        value = robot.task_value(qk, "pose", previous=previous)
        previous = value
        positions.append(value[:3])
        quaternions.append(value[3:])
        rotation = robot.placement(qk).rotation
        angles.append(float(np.arctan2(rotation[1, 0], rotation[0, 0])))
    out = {"position": np.array(positions)}
    if task == "planar":
        out["angle"] = np.unwrap(np.array(angles))
    elif task == "pose":
        out["orientation"] = np.array(quaternions)
        out["orientation_format"] = "quaternion [x, y, z, w] (scalar last)"
    return out


def forward_report(trajectory, robot, sample_times, task: str | None = None, *, singular_threshold: float = DEFAULT_SINGULAR_THRESHOLD) -> dict:
    """Task samples by forward kinematics and the singularity report of a joint motion.

    trajectory: callable (t (K,), order) -> (K, dof) (a PiecewisePolynomial); robot: a planner.robots.Robot with
    as many joints; sample_times: (K,) instants [s]; task: the robot's task (planar, planar_position, position,
    pose; default ``default_task``). Returns {"task", "time", "position" (K, 3), "angle" | "orientation",
    "velocity" (K, m): J q' (the task rows), "singularity": singularity_report}."""
    task = default_task(robot) if task is None else task
    times = np.asarray(sample_times, dtype=float)
    q = np.asarray(trajectory(times, 0), dtype=float)
    if q.ndim != 2 or q.shape[1] != robot.dof:
        raise InvalidProblem(
            f"robot {robot.name} has {robot.dof} joints but the plan has {q.shape[-1]} joints: give a robot with as many joints", loc=("robot",)
        )
    velocity = np.asarray(trajectory(times, 1), dtype=float)
    report = {"task": task, "time": times, **task_values(robot, task, q)}
    report["velocity"] = np.array([robot.task_jacobian(qk, task) @ vk for qk, vk in zip(q, velocity)])
    sigma = smallest_singular_values(robot, task, q)
    report["singularity"] = singularity_report(
        times, sigma, singular_threshold, lambda t: float(robot.singular_values(trajectory(np.array([t]), 0)[0], task)[-1])
    )
    report["singularity"]["samples"] = sigma
    return report


def plan_response(plan, fields: tuple[str, ...] | None = None, lists: bool = True, release: bool = False) -> dict:
    """``planner.contract.response(plan, fields, lists, release)`` plus ``task_space`` (forward_report at the
    sample instants, as JSON types) when ``plan.robot`` is not None and ``fields`` is None or names it.

    The task space is evaluated before the response may release the trajectory's derivative table."""
    robot = plan.robot
    with_task_space = robot is not None and (fields is None or "task_space" in fields)
    if with_task_space:
        trajectory = plan.trajectory
        times = sample_times(plan.problem, trajectory.start_time, trajectory.end_time)
        task_space = to_json_types(forward_report(trajectory, robot, times))
    body = response(plan, fields=fields, lists=lists, release=release)
    if with_task_space:
        body["task_space"] = task_space
    return body
