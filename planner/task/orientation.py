"""Orientations: parsing (quaternion, rotation matrix, Euler angles), the geodesic between two, errors.

Conventions, stated once:

- **quaternion** ``[x, y, z, w]``: scalar last (ROS ``geometry_msgs/Quaternion``, scipy); normalized within
  ``planner.robots.orientation.QUATERNION_TOLERANCE`` of unit norm, refused beyond.
- **matrix**: 3x3, rows of the matrix; orthonormal with determinant +1 within ``MATRIX_TOLERANCE``, then
  projected on the nearest rotation.
- **Euler angles** ``[a1, a2, a3]`` with ``sequence``, three axis letters: upper case (``"YXY"``) is
  *intrinsic*, about the moving axes, R = R_Y(a1) R_X(a2) R_Y(a3) (seed 004 Ex. 2); lower case (``"yxy"``) is
  *extrinsic*, about the fixed axes, R = R_y(a3) R_x(a2) R_y(a1). Radians unless ``degrees``. (scipy's
  ``Rotation.from_euler`` convention; the rule and the rotation are ``planner.robots.orientation``'s, which robot
  poses read too.)

The geodesic from R_start to R_goal: the relative rotation R_start^T R_goal = Rot(r, theta), axis r in the
start frame, theta in [0, pi]; R(s) = R_start Rot(r, s theta), s in [0, 1] (slerp), so the angular velocity in
the world frame is omega = theta R_start r ds/dt, about a fixed axis.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..robots.orientation import unit_quaternion

MATRIX_TOLERANCE = 1e-6
"""max |R^T R - I| accepted for a given rotation matrix (printed matrices carry 4-6 digits)."""


def from_quaternion(quaternion) -> np.ndarray:
    """(3, 3) rotation of a quaternion [x, y, z, w] (scalar last), normalized by the rule robot poses follow too
    (``planner.robots.orientation.unit_quaternion``); ValueError beyond its tolerance."""
    return Rotation.from_quat(unit_quaternion(quaternion)).as_matrix()


def from_matrix(matrix) -> np.ndarray:
    """(3, 3) the rotation matrix, checked (orthonormal, det +1 within MATRIX_TOLERANCE) and projected on SO(3)."""
    m = np.asarray(matrix, dtype=float)
    deviation = float(np.abs(m.T @ m - np.eye(3)).max())
    if not deviation <= MATRIX_TOLERANCE:
        raise ValueError(f"matrix is not orthonormal: max |R^T R - I| = {deviation:.3g} > {MATRIX_TOLERANCE:g}; give a rotation matrix")
    if not np.linalg.det(m) > 0:
        raise ValueError("matrix has determinant -1: a reflection, not a rotation")
    u, _, vt = np.linalg.svd(m)
    return u @ vt


def axis_angle(rotation: np.ndarray) -> tuple[np.ndarray, float]:
    """(unit axis (3,), angle in [0, pi]) of a rotation (3, 3); axis (0, 0, 1) for the identity."""
    vector = Rotation.from_matrix(rotation).as_rotvec()
    angle = float(np.linalg.norm(vector))
    if angle < 1e-15:
        return np.array([0.0, 0.0, 1.0]), 0.0
    return vector / angle, angle


def rotation_angle(rotation: np.ndarray) -> np.ndarray:
    """Angle [rad] of rotations (..., 3, 3), accurate at small angles (from the rotation vector, not the trace)."""
    rotations = np.asarray(rotation, dtype=float)
    flat = rotations.reshape(-1, 3, 3)
    angles = np.linalg.norm(Rotation.from_matrix(flat).as_rotvec(), axis=1)
    return angles.reshape(rotations.shape[:-2])


def orientation_error(target: np.ndarray, achieved: np.ndarray) -> np.ndarray:
    """Angle [rad] of target^T achieved for rotations (..., 3, 3): 0 when they agree."""
    return rotation_angle(np.swapaxes(target, -1, -2) @ achieved)


def exp_axis(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotations about one unit axis (3,) by angles (K,) (Rodrigues)."""
    return Rotation.from_rotvec(np.outer(angles, axis)).as_matrix()


class Geodesic:
    """The shortest rotation from start to goal (3, 3 each), R(s) = start Rot(axis, s angle), s in [0, 1].

    axis: (3,) unit axis in the start frame (seed 004 Ex. 2's r'); angle: [rad] in [0, pi] (its theta');
    world_axis: (3,) the same axis in the world frame, the fixed direction of the angular velocity."""

    def __init__(self, start: np.ndarray, goal: np.ndarray):
        self.start, self.goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        self.axis, self.angle = axis_angle(self.start.T @ self.goal)
        self.world_axis = self.start @ self.axis

    def at(self, s: np.ndarray) -> np.ndarray:
        """(K, 3, 3) R(s) for s (K,)."""
        return self.start @ exp_axis(self.axis, np.asarray(s, dtype=float) * self.angle)

    @property
    def angular_rate(self) -> np.ndarray:
        """(3,) dR/ds R^T as a vector: the world-frame angular velocity per unit ds/dt (constant)."""
        return self.angle * self.world_axis
