"""The JSON of POST /v1/task-plan: ``task_plan_json(plan)`` of a ``planner.task.plan.TaskPlan`` (plain JSON types,
non-finite numbers as null)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..contract import to_json_types
from .paths import TaskSamples

ORIENTATION_FORMATS = {
    "pose": "quaternion [x, y, z, w] (scalar last); angular velocity omega in the world frame (rad/s)",
    "planar": "angle phi (rad) of the tip's x axis about the base z axis",
}
"""The ``orientation_format`` of the path spaces with an orientation."""


def task_plan_json(plan) -> dict:
    """The response of a TaskPlan: robot, path, timing, joint and task samples, task error, IK, singularity, peaks,
    limits, limit check, time scaling, and what the mapping adds (joint_spline: ``joint_plan``)."""
    robot, mapped, report = plan.robot, plan.mapped, plan.report
    joints = mapped.joints
    ik = mapped.ik
    out = {
        "kind": "task_plan",
        "robot": {
            "name": robot.name,
            "dof": robot.dof,
            "joint_names": robot.joint_names,
            "joint_types": robot.joint_types,
            "tip_frame": robot.tip_frame,
        },
        "task_space": plan.request.task_space,
        "mapping": plan.mapping,
        "path": plan.path.describe(),
        "timing": {k: v for k, v in (plan.law_description or {}).items() if k != "body"},
        "start_time": plan.start_time,
        "duration": plan.duration,
        "samples": {
            "time": joints.time,
            "position": joints.position,
            "velocity": joints.velocity,
            "acceleration": joints.acceleration,
            "jerk": joints.jerk,
        },
        "task_samples": {
            "target": task_samples_json(mapped.target),
            "achieved": task_samples_json(report.achieved),
            "position_error": report.position_error,
            "orientation_error": report.orientation_error,
        },
        "task_error": plan.task_error(),
        "ik": {
            "knots": mapped.knot_times,
            "iterations": {"total": int(ik.iterations.sum()), "max": int(ik.iterations.max()), "mean": float(ik.iterations.mean())},
            "residual_max": float(ik.residuals.max()),
            "branch_jump_threshold": ik.threshold,
            "branch_switches": [s.as_dict() for s in ik.branch_switches],
            "notes": mapped.ik_notes,
        },
        "singularity": {**report.singularity, "samples": mapped.sigma},
        "peaks": {q: [{"joint": j, "value": float(v[j]), "time": float(t[j])} for j in range(robot.dof)] for q, (v, t) in report.peaks.items()},
        "peaks_from": mapped.peaks_from,
        "task_peaks": {name: {"value": v, "time": t} for name, (v, t) in report.task_peaks.items()},
        "limits": {
            **plan.limits,
            **({"position": plan.position_bounds.T} if plan.position_bounds is not None else {}),
            **({"task": plan.task_limits} if plan.task_limits else {}),
            "sources": plan.limit_sources,
        },
        "limits_check": report.limits_check,
        "time_scaling": report.time_scaling,
    }
    if plan.space in ORIENTATION_FORMATS:
        out["orientation_format"] = ORIENTATION_FORMATS[plan.space]
    out.update(mapped.response_fields())
    return finite_json(to_json_types(out))


def task_samples_json(samples: TaskSamples) -> dict:
    """{"position", "angle" (planar) | "orientation" (pose: sign-continuous quaternions [x, y, z, w]), "velocity", "acceleration"}."""
    out = {"position": samples.position}
    if samples.angle is not None:
        out["angle"] = samples.angle
    if samples.rotation is not None:
        quaternions = Rotation.from_matrix(samples.rotation).as_quat()
        flips = np.concatenate([[False], np.einsum("ij,ij->i", quaternions[1:], quaternions[:-1]) < 0])
        quaternions[np.logical_xor.accumulate(flips)] *= -1
        out["orientation"] = quaternions
    out["velocity"] = samples.velocity
    out["acceleration"] = samples.acceleration
    return out


def finite_json(value):
    """Replace non-finite floats (an absent limit is inf) by None, recursively: JSON has no inf."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [finite_json(v) for v in value]
    return value
