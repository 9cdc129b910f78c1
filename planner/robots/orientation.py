"""The orientation vocabulary shared by robot poses (``base``, ``tool``) and task-path poses, and its quaternion rule.

Words, the same in both places:

- ``quaternion`` ``[x, y, z, w]`` (scalar last): normalized when its norm is within ``QUATERNION_TOLERANCE`` of 1,
  refused beyond (``unit_quaternion``);
- ``matrix``, or its alias ``rotation``: a 3x3 rotation matrix (rows);
- ``euler`` ``[a1, a2, a3]`` with ``sequence`` (upper case intrinsic, lower case extrinsic; ``degrees``), scipy's
  convention (``planner.task.orientation``);
- ``rpy`` ``[roll, pitch, yaw]`` (radians): URDF's fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll), which is
  ``euler`` with the extrinsic sequence ``"xyz"`` (``RPY_SEQUENCE``).
"""

from __future__ import annotations

import math

import numpy as np

QUATERNION_TOLERANCE = 1e-3
"""| |q| - 1 | accepted for a given quaternion before it is normalized (4 printed digits give ~1e-4)."""
RPY_SEQUENCE = "xyz"
"""rpy [roll, pitch, yaw] is euler [roll, pitch, yaw] about the fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)."""
ORIENTATION_WORDS = ("quaternion", "matrix", "rotation", "euler", "rpy")
"""The orientation forms a pose accepts (rotation is matrix by another name)."""


def unit_quaternion(quaternion) -> np.ndarray:
    """(4,) the quaternion [x, y, z, w] normalized; ValueError (saying the rule) if a component is not finite or its
    norm is farther than QUATERNION_TOLERANCE from 1."""
    q = np.asarray(quaternion, dtype=float).reshape(4)
    norm = float(np.linalg.norm(q))
    if not math.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise ValueError(f"quaternion [x, y, z, w] must have unit norm (within {QUATERNION_TOLERANCE:g}), got norm {norm:.9g}: divide it by its norm")
    return q / norm
