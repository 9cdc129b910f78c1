"""The report of a mapped task plan: the achieved task by forward kinematics, singularities, peaks, the limit check
and the uniform time scaling.

    report = task_report(result, space, task_limits, law_description)   # result: a planner.task.mapping result

Uniform time scaling of the timing law (t' = t0 + k (t - t0)) divides the r-th joint and task derivatives by k^r and
keeps the path, so k = max over every limited quantity of (peak / limit)^(1/r) (``scaling_factor``). A mapping with
a check and scaling of its own (the joint spline's joint plan, without task limits) gives those instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..limits import LIMIT_TOLERANCE, QUANTITY_ORDER, position_within
from .forward import singularity_report
from .kinematics import achieved_task
from .paths import TaskSamples

TASK_QUANTITIES = {"linear_velocity": 1, "angular_velocity": 1, "linear_acceleration": 2, "angular_acceleration": 2}
"""Task limits and their derivative orders."""

Peaks = dict[str, tuple[np.ndarray, np.ndarray]]
"""{quantity: (values (dof,), times (dof,))}: the signed value of the largest |value| per joint and its instant [s]."""


@dataclass(frozen=True)
class TaskReport:
    """achieved (TaskSamples by FK); position_error [m], orientation_error [rad] (K,); singularity
    (singularity_report); peaks (Peaks); task_peaks {quantity: (value, time)}; limits_check, time_scaling (JSON dicts or None)."""

    achieved: TaskSamples
    position_error: np.ndarray
    orientation_error: np.ndarray
    singularity: dict
    peaks: Peaks
    task_peaks: dict[str, tuple[float, float]]
    limits_check: dict | None
    time_scaling: dict | None


def task_quantities(samples: TaskSamples) -> dict[str, np.ndarray]:
    """{linear_velocity, angular_velocity, linear_acceleration, angular_acceleration: (K,) norms} of a timed motion."""
    return {
        "linear_velocity": np.linalg.norm(samples.linear_velocity, axis=1),
        "angular_velocity": np.linalg.norm(samples.angular_velocity, axis=1),
        "linear_acceleration": np.linalg.norm(samples.linear_acceleration, axis=1),
        "angular_acceleration": np.linalg.norm(samples.angular_acceleration, axis=1),
    }


def position_violations(position_bounds: np.ndarray | None, q: np.ndarray, times: np.ndarray) -> list[dict]:
    """The samples q (K, dof) at times (K,) outside position_bounds (2, dof): the lowest and the highest per joint."""
    if position_bounds is None:
        return []
    lower, upper = position_bounds
    out = []
    for j in range(q.shape[1]):
        inside = position_within(q[:, j], lower[j], upper[j])
        if not inside.all():
            low, high = int(np.argmin(q[:, j])), int(np.argmax(q[:, j]))
            if q[low, j] < lower[j]:
                out.append({"joint": j, "quantity": "position", "peak": float(q[low, j]), "limit": float(lower[j]), "time": float(times[low])})
            if q[high, j] > upper[j]:
                out.append({"joint": j, "quantity": "position", "peak": float(q[high, j]), "limit": float(upper[j]), "time": float(times[high])})
    return out


def scaling_factor(limits: dict[str, np.ndarray], peaks: Peaks, task_limits: dict[str, float], task_peaks: dict) -> tuple[float, dict | None]:
    """(k, binding): the minimal uniform factor of the timing law to the joint limits {quantity: (dof,)} and the task
    limits {quantity: value}, and what sets it ({"joint", "quantity", "time"}, or None for a stationary motion)."""
    best, binding = 0.0, None
    for quantity, limit in limits.items():
        value, at = peaks[quantity]
        power = 1.0 / QUANTITY_ORDER[quantity]
        for j in range(limit.shape[0]):
            if np.isfinite(limit[j]) and value[j]:
                k = (abs(value[j]) / limit[j]) ** power
                if k > best:
                    best, binding = k, {"joint": j, "quantity": quantity, "time": float(at[j])}
    for quantity, limit in task_limits.items():
        value, at = task_peaks[quantity]
        if value:
            k = (value / limit) ** (1.0 / TASK_QUANTITIES[quantity])
            if k > best:
                best, binding = k, {"joint": None, "quantity": quantity, "time": at}
    return best, binding


def limits_check(result, peaks: Peaks, task_limits: dict, task_peaks: dict) -> dict | None:
    """{"satisfied", "checked_by", "violations"}: the mapping's own check, else the peaks against the joint and task limits."""
    own, check = result.own_limits_check(task_limits)
    if own:
        return check
    setting = result.setting
    limits = setting.limits
    if not limits and setting.position_bounds is None and not task_limits:
        return None
    violations = position_violations(setting.position_bounds, result.joints.position, result.times)
    for quantity, limit in limits.items():
        value, at = peaks[quantity]
        for j in range(setting.robot.dof):
            if abs(value[j]) > limit[j] * (1 + LIMIT_TOLERANCE):
                violations.append({"joint": j, "quantity": quantity, "peak": float(value[j]), "limit": float(limit[j]), "time": float(at[j])})
    for quantity, limit in task_limits.items():
        value, at = task_peaks[quantity]
        if value > limit * (1 + LIMIT_TOLERANCE):
            violations.append({"joint": None, "quantity": quantity, "peak": value, "limit": float(limit), "time": at})
    return {"satisfied": not violations, "checked_by": result.checked_by, "violations": violations}


def time_scaling(result, peaks: Peaks, task_limits: dict, task_peaks: dict, law_description: dict | None) -> dict | None:
    """{"factor", "duration", "binding", "applied": False, "notes"}: the uniform scaling to the limits (not applied
    here: ``TaskPlan.time_scaled`` replans), the mapping's own, or None (mode "none", or no limits)."""
    setting = result.setting
    if setting.time_scaling == "none" or not (setting.limits or task_limits):
        return None
    own, scaling = result.own_time_scaling(task_limits)
    if own:
        return scaling
    factor, binding = scaling_factor(setting.limits, peaks, task_limits, task_peaks)
    notes = []
    if binding is None:
        factor = 1.0
        notes.append("the motion is stationary: scaling is undefined, the duration is kept")
    law = result.motion.law
    start = law.start_time
    if binding is not None:
        binding["scaled_time"] = start + factor * (binding["time"] - start)
    if abs(law_description["start_rate"] if law_description else 0.0) > 0:
        notes.append("the timing law starts with a non-zero speed: uniform scaling divides it by the factor")
    for v in position_violations(setting.position_bounds, result.joints.position, result.times):
        notes.append(
            f"joint {v['joint']} position {v['peak']:.9g} at t={v['time']:.6g} is outside its bound {v['limit']:.9g}: uniform time scaling cannot change positions"
        )
    notes.extend(result.scaling_notes())
    return {"factor": factor, "duration": factor * law.duration, "binding": binding, "applied": False, "notes": notes}


def task_report(result, space: str, task_limits: dict, law_description: dict | None, applied_scaling: dict | None = None) -> TaskReport:
    """The report of a mapping result (PointwiseResult or JointSplineResult) in the path's space; applied_scaling:
    the time scaling of a plan replanned with it (``TaskPlan.time_scaled``), instead of a new one."""
    setting, times = result.setting, result.times
    joints = result.joints
    achieved = achieved_task(setting.robot, setting.task, space, joints.position, joints.velocity, joints.acceleration, result.target)
    position_error, orientation_error = result.target.errors(achieved)
    singularity = singularity_report(times, result.sigma, setting.request.singular_threshold, result.sigma_at)
    peaks = result.peaks()
    task_peaks = {}
    for name, values in task_quantities(achieved).items():
        k = int(np.argmax(values)) if values.size else 0
        task_peaks[name] = (float(values[k]) if values.size else 0.0, float(times[k]))
    check = limits_check(result, peaks, task_limits, task_peaks)
    scaling = applied_scaling if applied_scaling is not None else time_scaling(result, peaks, task_limits, task_peaks, law_description)
    return TaskReport(achieved, position_error, orientation_error, singularity, peaks, task_peaks, check, scaling)
