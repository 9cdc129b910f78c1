"""The tasks a robot's tip can follow, and the world-aligned frame Jacobians they take their rows from.

Below both the robot model (planner.robots.model) and inverse kinematics (planner.robots.ik), which read them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

TASKS: dict[str, tuple[int, ...]] = {"planar": (0, 1, 5), "planar_position": (0, 1), "position": (0, 1, 2), "pose": (0, 1, 2, 3, 4, 5)}
"""Task name -> the rows of the world-aligned Jacobian (vx, vy, vz, wx, wy, wz) it keeps."""
TASK_VALUE_SIZE = {"planar": 3, "planar_position": 2, "position": 3, "pose": 7}
"""Length of a task value: pose is x, y, z and the unit quaternion qx, qy, qz, qw."""
PLANAR_TASKS = ("planar", "planar_position")
"""The tasks of a robot that moves in its base xy plane."""
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frame_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, frame: int) -> np.ndarray:
    """(6, nv) world-aligned Jacobian of a frame at q (rows vx, vy, vz, wx, wy, wz), also for one joint (eigenpy hands a
    6 x 1 matrix back as a (6,) vector)."""
    return np.asarray(pin.computeFrameJacobian(model, data, q, frame, LWA)).reshape(6, model.nv)


def frame_jacobian_derivative(model: pin.Model, data: pin.Data, q: np.ndarray, dq: np.ndarray, frame: int) -> np.ndarray:
    """(6, nv) time derivative of ``frame_jacobian`` along dq."""
    pin.computeJointJacobiansTimeVariation(model, data, q, dq)
    pin.updateFramePlacement(model, data, frame)
    return np.asarray(pin.getFrameJacobianTimeVariation(model, data, frame, LWA)).reshape(6, model.nv)
