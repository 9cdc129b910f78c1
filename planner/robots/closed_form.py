"""Closed-form inverse kinematics of the catalogue's planar robots: every branch, from the seeds' own formulas.

Each function takes (robot, target (k,), task) and returns the candidate configurations (possibly none: out of
reach), or None when it has no closed form for that task. Link lengths are read from the robot's DH table, so a
formula and its robot cannot drift apart; ``verify`` checks a closed form against Pinocchio's forward kinematics.
The IK (``planner.robots.ik``) shifts revolute joints by 2 pi, drops branches outside the limits, and polishes.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _position(target: np.ndarray, task: str) -> tuple[float, float] | None:
    if task == "planar_position":
        return float(target[0]), float(target[1])
    if task == "position":  # z must be 0 for a planar robot: the numeric polish reports the residual otherwise
        return float(target[0]), float(target[1])
    return None


def rpr_planar(robot, target: np.ndarray, task: str) -> list[np.ndarray] | None:
    """Seed 002 Ex. 3 (d), eq. (18): x = L cos(q1 + q3) + q2 sin q1, y = L sin(q1 + q3) - q2 cos q1, phi = q1 + q3.

    With phi given: q2 (sin q1, -cos q1) = (x - L cos phi, y - L sin phi), so q1 = atan2(wx, -wy), q2 = |w| >= 0,
    q3 = phi - q1; the q2 < 0 branch (q1 + pi, -|w|) is the second candidate (outside the seed's range q2 >= 0)."""
    if task != "planar":
        return None
    length = robot.dh.dh.joints[2].a
    x, y, phi = map(float, target)
    wx, wy = x - length * math.cos(phi), y - length * math.sin(phi)
    reach = math.hypot(wx, wy)
    q1 = math.atan2(wx, -wy)
    return [np.array([q1, reach, phi - q1]), np.array([q1 + math.pi, -reach, phi - q1 - math.pi])]


def pr_planar(robot, target: np.ndarray, task: str) -> list[np.ndarray] | None:
    """Seed 004 Ex. 4: p = (q1 + L cos q2, L sin q2), so q1 = px -+ sqrt(L^2 - py^2), q2 = atan2(py, px - q1);
    the '-' branch (the second link's base left of the point) first, then '+'. Out of reach if |py| > L."""
    position = _position(target, task)
    if position is None:
        return None
    length = robot.dh.dh.joints[1].a
    px, py = position
    radicand = length * length - py * py
    if radicand < -1e-12 * length * length:
        return []
    root = math.sqrt(max(radicand, 0.0))
    branches = []
    for q1 in (px - root, px + root):
        branches.append(np.array([q1, math.atan2(py, px - q1)]))
    return branches


def rp_planar(robot, target: np.ndarray, task: str) -> list[np.ndarray] | None:
    """Seed 003 Ex. 4's RP robot: p = q2 (cos q1, sin q1): q1 = atan2(py, px), q2 = |p|, or (q1 + pi, -|p|)."""
    position = _position(target, task)
    if position is None:
        return None
    px, py = position
    reach = math.hypot(px, py)
    q1 = math.atan2(py, px)
    return [np.array([q1, reach]), np.array([q1 + math.pi, -reach])]


def three_r_planar(robot, target: np.ndarray, task: str) -> list[np.ndarray] | None:
    """Seed 003 Ex. 3, eqs. (13)-(15): the wrist p2 = p - l3 (cos phi, sin phi); c2 = (|p2|^2 - l1^2 - l2^2) / (2 l1 l2),
    q2 = atan2(+-sqrt(1 - c2^2), c2), q1 = atan2(s1, c1) with c1 = p2x (l1 + l2 c2) + p2y l2 s2, s1 = p2y (l1 + l2 c2)
    - p2x l2 s2, q3 = phi - q1 - q2. Out of reach if |c2| > 1."""
    if task != "planar":
        return None
    l1, l2, l3 = (row.a for row in robot.dh.dh.joints)
    x, y, phi = map(float, target)
    wx, wy = x - l3 * math.cos(phi), y - l3 * math.sin(phi)
    c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(c2) > 1 + 1e-12:
        return []
    c2 = max(-1.0, min(1.0, c2))
    branches = []
    for sign in (1.0, -1.0):
        s2 = sign * math.sqrt(1 - c2 * c2)
        q2 = math.atan2(s2, c2)
        q1 = math.atan2(wy * (l1 + l2 * c2) - wx * l2 * s2, wx * (l1 + l2 * c2) + wy * l2 * s2)
        branches.append(np.array([q1, q2, phi - q1 - q2]))
    return branches


CLOSED_FORMS: dict[str, Callable] = {"rpr-planar": rpr_planar, "pr-planar": pr_planar, "rp-planar": rp_planar, "3r-planar": three_r_planar}
"""Closed-form kind (the catalogue's ``closed_form`` field) -> function."""
TASK_OF = {"rpr-planar": "planar", "pr-planar": "planar_position", "rp-planar": "planar_position", "3r-planar": "planar"}


def verify(robot, kind: str, samples: int = 5, tolerance: float = 1e-9) -> None:
    """Check a closed form against Pinocchio's forward kinematics at random configurations: each branch returned
    for FK(q) must reach FK(q), and one of them must be q (up to 2 pi). Raises AssertionError otherwise."""
    function, task = CLOSED_FORMS[kind], TASK_OF[kind]
    rng = np.random.default_rng(1)
    for _ in range(samples):
        q = robot._random_configuration(rng)
        target = robot.task_value(q, task)
        branches = function(robot, target, task)
        assert branches, f"{kind}: no branch for a reachable target"
        best = math.inf
        for branch in branches:
            reached = robot.task_value(branch, task, previous=target)
            assert np.abs(reached - target).max() < tolerance, f"{kind}: a branch misses the target by {np.abs(reached - target).max():.3g}"
            wrapped = np.where(robot._revolute, np.angle(np.exp(1j * (branch - q))), branch - q)
            best = min(best, float(np.abs(wrapped).max()))
        assert best < 1e-6, f"{kind}: no branch recovers q (closest {best:.3g})"
