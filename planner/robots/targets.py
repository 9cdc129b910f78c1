"""Task targets as inverse kinematics uses them, and how far the tip at q is from one.

A target is a (k,) array for the planar, planar_position and position tasks and (p (3,), R (3, 3)) for pose
(given as a (4, 4) homogeneous matrix, a pin.SE3 or (x, y, z, qx, qy, qz, qw)). Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from ..caps import CAPS
from ..errors import InvalidProblem
from .jacobians import TASK_VALUE_SIZE, TASKS
from .model import Robot

MAX_IK_SAMPLES = int(getattr(CAPS, "max_task_samples", CAPS.max_samples))
"""Targets in one path (PLANNER_MAX_TASK_SAMPLES)."""


def normalized_target(robot: Robot, target: Any, task: str):
    """A target as the solver uses it: a (k,) array for planar / planar_position / position, (p (3,), R (3, 3)) for pose.

    A pose target is a (4, 4) homogeneous matrix, a pin.SE3, or (x, y, z, qx, qy, qz, qw)."""
    if task == "pose":
        if isinstance(target, pin.SE3):
            return np.array(target.translation), np.array(target.rotation)
        array = finite_array(target, "target")
        if array.shape == (4, 4):
            rotation = array[:3, :3]
            if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) < 0:
                raise InvalidProblem("target: the upper-left 3x3 block of a pose must be a rotation matrix", loc=("target",))
            return array[:3, 3].copy(), rotation.copy()
        if array.shape == (7,):
            norm = float(np.linalg.norm(array[3:]))
            if abs(norm - 1.0) > 1e-6:
                raise InvalidProblem(f"target: the quaternion (qx, qy, qz, qw) must have unit norm, got {norm:.9g}", loc=("target",))
            qx, qy, qz, qw = array[3:] / norm
            return array[:3].copy(), pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
        raise InvalidProblem(f"target: a pose is a 4x4 matrix or (x, y, z, qx, qy, qz, qw), got shape {array.shape}", loc=("target",))
    array = finite_array(target, "target")
    size = TASK_VALUE_SIZE[task]
    if array.shape != (size,):
        raise InvalidProblem(f"target: a {task} target has {size} values, got shape {array.shape}", loc=("target",))
    return array


def finite_array(value: Any, field_name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidProblem(f"{field_name} must be numbers", loc=(field_name,)) from None
    if not np.isfinite(array).all():
        raise InvalidProblem(f"{field_name} holds a non-finite number (NaN or infinity): targets must be finite", loc=(field_name,))
    return array


def task_error_vector(placement: pin.SE3, goal, task: str) -> np.ndarray:
    """Target minus achieved, world frame: (k,) with the task's rows (pose: p_t - p, log3(R_t R^T))."""
    return error_of(placement.translation, placement.rotation, goal, task)


def error_of(p: np.ndarray, rotation: np.ndarray, goal, task: str) -> np.ndarray:
    if task == "pose":
        target_p, target_r = goal
        error = np.empty(6)
        error[:3] = target_p - p
        error[3:] = pin.log3(target_r.dot(rotation.T))  # ndarray.dot: a third of matmul's overhead on 3x3
        return error
    if task == "position":
        return goal - p
    if task == "planar_position":
        return goal - p[:2]
    phi = math.atan2(rotation[1, 0], rotation[0, 0])
    delta = goal[2] - phi
    delta -= 2.0 * math.pi * math.floor((delta + math.pi) / (2.0 * math.pi))
    return np.array([goal[0] - p[0], goal[1] - p[1], delta])


UNITS_HINT_RATIO = 10.0
"""A target farther from the closest tip position than this many times the tip's distance from the base (there) is
most likely in the wrong unit: the unreachable message says lengths are in metres."""


def gap_message(task: str, error: np.ndarray, tip: np.ndarray) -> str:
    """How far the closest configuration found leaves the target: position gap [m], orientation gap [rad] (task rows),
    and a units hint when the gap dwarfs the arm's own size."""
    rows = TASKS[task]
    position = float(np.linalg.norm([e for e, r in zip(error, rows) if r < 3]))
    angle = float(np.linalg.norm([e for e, r in zip(error, rows) if r >= 3]))
    parts = [f"the closest the tip gets is {position:.3g} m from the target's position"]
    if any(r >= 3 for r in rows):
        parts.append(f"{angle:.3g} rad from its orientation")
    text = " and ".join(parts)
    reach = float(np.linalg.norm(tip[:2] if task in ("planar", "planar_position") else tip))
    if position > UNITS_HINT_RATIO * max(reach, 1e-9):
        text += (
            f": the target is {position:.3g} m away from anything the tip reaches (it gets {reach:.3g} m from the base), "
            "and lengths are in metres: a path in millimetres is 1000 times too far"
        )
    return text


def shown_target(goal, task: str) -> list[float]:
    if task == "pose":
        p, rotation = goal
        return [*map(float, p), *map(float, pin.Quaternion(rotation).coeffs())]
    return [float(v) for v in goal]


def path_targets(robot: Robot, targets: Any, task: str) -> list:
    """The targets as the solver's goals; arrays are checked in one pass ((N, k), (N, 7) or (N, 4, 4) poses)."""
    items = targets
    if isinstance(targets, (list, tuple)) and targets and isinstance(targets[0], pin.SE3):
        items = [np.array(t.homogeneous) for t in targets]
    array = finite_array(items, "targets")
    count = len(array) if array.ndim else 0
    if count == 0:
        raise InvalidProblem("targets is empty: give at least one target", loc=("targets",))
    if count > MAX_IK_SAMPLES:
        raise InvalidProblem(f"targets has {count} entries, above the cap {MAX_IK_SAMPLES} (PLANNER_MAX_TASK_SAMPLES)", loc=("targets",))
    size = TASK_VALUE_SIZE[task]
    if task == "pose" and array.shape[1:] == (4, 4):
        rotations = array[:, :3, :3]
        error = np.abs(rotations @ rotations.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
        bad = np.flatnonzero((error > 1e-6) | (np.linalg.det(rotations) < 0))
        if bad.size:
            raise InvalidProblem(f"targets[{bad[0]}]: the upper-left 3x3 block of a pose must be a rotation matrix", loc=("targets", int(bad[0])))
        return list(zip(array[:, :3, 3], rotations))
    if array.ndim != 2 or array.shape[1] != size:
        also = " or (N, 4, 4) poses" if task == "pose" else ""
        raise InvalidProblem(f"targets: give (N, {size}) {task} values{also}, got shape {array.shape}", loc=("targets",))
    if task == "pose":
        norms = np.linalg.norm(array[:, 3:], axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > 1e-6)
        if bad.size:
            raise InvalidProblem(
                f"targets[{bad[0]}]: the quaternion (qx, qy, qz, qw) must have unit norm, got {norms[bad[0]]:.9g}", loc=("targets", int(bad[0]))
            )
        return [(row[:3], pin.Quaternion(row[6], row[3], row[4], row[5]).normalized().toRotationMatrix()) for row in array]
    return list(array)


def task_error(robot: Robot, q: Any, target: Any, task: str = "pose") -> tuple[float, float]:
    """(position error [m], orientation error [rad]) of the tip of ``robot`` at q (dof,) against a target, by forward kinematics."""
    rows = robot._task(task)
    goal = normalized_target(robot, target, task)
    error = task_error_vector(robot.placement(q), goal, task)
    linear = [i for i, r in enumerate(rows) if r < 3]
    angular = [i for i, r in enumerate(rows) if r >= 3]
    return float(np.linalg.norm(error[linear])), float(np.linalg.norm(error[angular])) if angular else 0.0
