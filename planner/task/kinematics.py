"""Joint motion from a task motion, and task motion from a joint motion: the differential kinematics both ways.

    velocity, acceleration, sigma = joint_derivatives(robot, task, q, task_velocity, task_acceleration)
    achieved = achieved_task(robot, task, space, q, velocity, reference)

q' = J^+ r' + N v0 and q'' = J^+ (r'' - J' q') + N a0 (N = I - J^+ J; v0, a0 the IK path's finite-difference rates, its
self-motion, when given: ``joint_derivatives``), with J the task rows of Pinocchio's world-aligned frame Jacobian and J'
its time variation along q' (``Robot.task_jacobian``, ``Robot.task_jacobian_derivative``); J^+ the Moore-Penrose
pseudo-inverse (the minimum-norm joint velocity for a redundant robot). Shapes: q (K, dof); task vectors (K, m).
"""

from __future__ import annotations

import numpy as np

from ..robots import TASKS
from ..robots.jacobians import frame_jacobian, frame_jacobian_derivative
from .paths import TaskSamples

PSEUDO_INVERSE_RCOND = 1e-12
"""Singular values below this times the largest are treated as zero by the pseudo-inverse (at a singularity)."""
SPACE_TASK = {"planar": "planar", "position": "position", "pose": "pose"}
"""Task space of a request -> the robot's task (the rows of the Jacobian: planar vx, vy, wz; position vx, vy, vz; pose all 6)."""


def robot_task(robot, space: str) -> str:
    """The robot's task for a task space: ``planar_position`` (rows vx, vy) for the position of a planar robot, whose
    z row is identically zero (its tip stays in a plane z = c), else SPACE_TASK."""
    return "planar_position" if space == "position" and robot.planar else SPACE_TASK[space]


def task_rows(task: str, vectors: np.ndarray) -> np.ndarray:
    """Task vectors (K, m) of the space restricted to the robot task's rows (planar_position: x, y of x, y, z)."""
    return vectors[:, :2] if task == "planar_position" else vectors


class _Kinematics:
    """Pinocchio calls on a robot's model for one task, without the per-call checks of ``Robot`` (hot loops)."""

    def __init__(self, robot, task: str):
        import pinocchio as pin

        robot._task(task)  # checks the task against the robot once
        self.pin, self.model, self.data, self.tip = pin, robot.model, robot.data, robot.tip_id
        self.rows = list(TASKS[task])
        self.frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return frame_jacobian(self.model, self.data, q, self.tip)[self.rows]

    def jacobian_derivative(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return frame_jacobian_derivative(self.model, self.data, q, dq, self.tip)[self.rows]

    def placement(self, q: np.ndarray):
        self.pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.tip]


def joint_derivatives(
    robot,
    task: str,
    q: np.ndarray,
    task_velocity: np.ndarray,
    task_acceleration: np.ndarray,
    null_velocity: np.ndarray | None = None,
    null_acceleration: np.ndarray | None = None,
):
    """(velocity (K, dof), acceleration (K, dof), smallest singular value of J (K,)) along configurations q (K, dof).

    q' = J^+ r' + N v0 and q'' = J^+ (r'' - J' q') + N a0, N = I - J^+ J the projector on the null space of J
    (zero for a non-redundant robot away from singularities); v0, a0 (K, dof): null_velocity, null_acceleration
    (the finite differences of the IK samples: the self-motion the IK path actually makes), zero if not given."""
    kinematics = _Kinematics(robot, task)
    q = np.asarray(q, dtype=float)
    task_velocity, task_acceleration = task_rows(task, task_velocity), task_rows(task, task_acceleration)
    count = q.shape[0]
    velocity = np.empty_like(q)
    acceleration = np.empty_like(q)
    sigma = np.empty(count)
    for k in range(count):
        jacobian = kinematics.jacobian(q[k])
        u, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
        sigma[k] = singular[-1]  # min(k, dof) values, descending
        inverse = _pseudo_inverse(u, singular, vt)
        null = None if null_velocity is None else np.eye(q.shape[1]) - inverse @ jacobian
        velocity[k] = inverse @ task_velocity[k]
        if null is not None:
            velocity[k] += null @ null_velocity[k]
        derivative = kinematics.jacobian_derivative(q[k], velocity[k])
        acceleration[k] = inverse @ (task_acceleration[k] - derivative @ velocity[k])
        if null is not None and null_acceleration is not None:
            acceleration[k] += null @ null_acceleration[k]
    return velocity, acceleration, sigma


def _pseudo_inverse(u: np.ndarray, singular: np.ndarray, vt: np.ndarray) -> np.ndarray:
    keep = singular > PSEUDO_INVERSE_RCOND * max(float(singular[0]), 1e-300)
    return (vt[keep].T / singular[keep]) @ u[:, keep].T


def achieved_task(
    robot, task: str, space: str, q: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, reference: TaskSamples | None = None
) -> TaskSamples:
    """The task motion the joints produce, by forward kinematics: pose at q (K, dof), task velocity J q' and
    acceleration J q'' + J' q' (velocity, acceleration (K, dof)); planar angles unwrapped to the reference's (within pi)."""
    kinematics = _Kinematics(robot, task)
    q = np.asarray(q, dtype=float)
    count = q.shape[0]
    rows = len(kinematics.rows)
    positions, rotations = np.empty((count, 3)), np.empty((count, 3, 3))
    task_velocity, task_acceleration = np.zeros((count, rows)), np.zeros((count, rows))
    for k in range(count):
        jacobian = kinematics.jacobian(q[k])  # also places the frames (forward kinematics)
        derivative = kinematics.jacobian_derivative(q[k], velocity[k])
        placement = kinematics.data.oMf[kinematics.tip]
        positions[k], rotations[k] = placement.translation, placement.rotation
        task_velocity[k] = jacobian @ velocity[k]
        task_acceleration[k] = jacobian @ acceleration[k] + derivative @ velocity[k]
    angles = None
    if space == "planar":
        angles = np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0])
        if reference is not None and reference.angle is not None:
            angles = angles + 2 * np.pi * np.round((reference.angle - angles) / (2 * np.pi))
    if task == "planar_position":  # the z row of a planar robot's Jacobian is zero: z' = z'' = 0
        task_velocity, task_acceleration = (np.column_stack([v, np.zeros(count)]) for v in (task_velocity, task_acceleration))
    return TaskSamples(
        space,
        positions[:, :2] if space == "planar" else positions,
        angles,
        rotations if space == "pose" else None,
        task_velocity,
        task_acceleration,
    )


def smallest_singular_values(robot, task: str, q: np.ndarray) -> np.ndarray:
    """(K,) sigma_min of the task Jacobian at configurations q (K, dof)."""
    kinematics = _Kinematics(robot, task)
    return np.array([float(np.linalg.svd(kinematics.jacobian(qk), compute_uv=False)[-1]) for qk in np.asarray(q, dtype=float)])


def targets_of(samples: TaskSamples, task: str | None = None) -> np.ndarray:
    """IK targets of task samples: planar (K, 3) x, y, phi; position (K, 3) (planar_position: (K, 2) x, y);
    pose (K, 4, 4) homogeneous."""
    if samples.space == "planar":
        return np.column_stack([samples.position, samples.angle])
    if samples.space == "position":
        return np.array(samples.position[:, :2] if task == "planar_position" else samples.position)
    poses = np.zeros((len(samples), 4, 4))
    poses[:, :3, :3] = samples.rotation
    poses[:, :3, 3] = samples.position
    poses[:, 3, 3] = 1.0
    return poses
