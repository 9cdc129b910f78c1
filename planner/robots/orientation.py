"""The orientation vocabulary shared by robot poses (``base``, ``tool``) and task-path poses, and its quaternion rule.

Words, the same in both places:

- ``quaternion`` ``[x, y, z, w]`` (scalar last): normalized when its norm is within ``QUATERNION_TOLERANCE`` of 1,
  refused beyond (``unit_quaternion``);
- ``matrix``, or its alias ``rotation``: a 3x3 rotation matrix (rows);
- ``euler`` ``[a1, a2, a3]`` with ``sequence`` (upper case intrinsic, lower case extrinsic; ``degrees``), scipy's
  convention (``euler_sequence_error``, ``from_euler``);
- ``rpy`` ``[roll, pitch, yaw]`` (radians): URDF's fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll), which is
  ``euler`` with the extrinsic sequence ``"xyz"`` (``RPY_SEQUENCE``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

QUATERNION_TOLERANCE = 1e-3
"""| |q| - 1 | accepted for a given quaternion before it is normalized (4 printed digits give ~1e-4)."""
RPY_SEQUENCE = "xyz"
"""rpy [roll, pitch, yaw] is euler [roll, pitch, yaw] about the fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
ORIENTATION_WORDS = ("quaternion", "matrix", "rotation", "euler", "rpy")
"""The orientation forms a pose accepts (rotation is matrix by another name)."""
EULER_AXES = frozenset("xyz")


def unit_quaternion(quaternion) -> np.ndarray:
    """(4,) the quaternion [x, y, z, w] normalized; ValueError (saying the rule) if a component is not finite or its
    norm is farther than QUATERNION_TOLERANCE from 1."""
    q = np.asarray(quaternion, dtype=float).reshape(4)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise ValueError(f"quaternion [x, y, z, w] must have unit norm (within {QUATERNION_TOLERANCE:g}), got norm {norm:.9g}: divide it by its norm")
    return q / norm


def euler_sequence_error(sequence: str) -> str | None:
    """Why an Euler axis sequence is invalid, or None: three letters of x/y/z, all upper (intrinsic) or all lower
    (extrinsic), no axis twice in a row."""
    if len(sequence) != 3 or not set(sequence.lower()) <= EULER_AXES or not (sequence.isupper() or sequence.islower()):
        return (
            f"sequence {sequence!r} must be three axis letters of x, y, z, all upper case (intrinsic, about the moving axes, "
            "e.g. 'YXY') or all lower case (extrinsic, about the fixed axes, e.g. 'yxy')"
        )
    if sequence[0].lower() == sequence[1].lower() or sequence[1].lower() == sequence[2].lower():
        return f"sequence {sequence!r} repeats an axis in a row: consecutive rotations must be about different axes (e.g. 'ZYZ', 'XYZ')"
    return None


def from_euler(angles, sequence: str, degrees: bool = False) -> np.ndarray:
    """(3, 3) rotation of Euler angles about ``sequence`` (upper case intrinsic, lower case extrinsic)."""
    error = euler_sequence_error(sequence)
    if error:
        raise ValueError(error)
    return Rotation.from_euler(sequence, np.asarray(angles, dtype=float), degrees=degrees).as_matrix()
