"""Robots: serial robot models on Pinocchio (DH table, URDF or catalogue), task-space kinematics, inverse kinematics.

    >>> from planner.robots import catalogue_robot, robot_from_spec
    >>> robot = catalogue_robot("rpr-planar")                      # seed 002's RPR robot (L = 1 m, q2 >= 0)
    >>> robot.task_value([1.3641, 2.4943, -2.0239], "planar")      # x, y [m], phi [rad]
    >>> robot.task_jacobian([1.3641, 2.4943, -2.0239], "planar")   # rows vx, vy, wz
    >>> robot.inverse_kinematics([3.2313, -1.125, -0.6599], "planar", [1, 2, -2]).q
    >>> robot_from_spec({"dh": {"convention": "modified", "joints": [...]}, "tool": {"position": [0, 0, 0.1]}})

Kinematics (forward, Jacobian, its time derivative, URDF parsing) come from Pinocchio; ``planner.robots.ik`` is a
damped least-squares iteration on its Jacobian. Units: metres, radians, seconds.
"""

from ..schema import urdf_builds_deferred, urdf_deferred
from .catalogue import (
    CATALOGUE,
    URDFBuildRefused,
    catalogue_description,
    catalogue_robot,
    catalogue_summaries,
    robot_cache_info,
    robot_from_spec,
)
from .ik import DEFAULT_TOLERANCE, BranchSwitch, IKPath, IKResult, inverse_kinematics, inverse_kinematics_along
from .model import PLANAR_TASKS, TASK_VALUE_SIZE, TASKS, Robot
from .schema import RobotSpec, parse_robot_spec, pose_matrix

__all__ = [
    "Robot",
    "CATALOGUE",
    "catalogue_robot",
    "robot_from_spec",
    "robot_cache_info",
    "urdf_builds_deferred",
    "urdf_deferred",
    "URDFBuildRefused",
    "catalogue_summaries",
    "catalogue_description",
    "RobotSpec",
    "parse_robot_spec",
    "pose_matrix",
    "TASKS",
    "TASK_VALUE_SIZE",
    "PLANAR_TASKS",
    "IKResult",
    "IKPath",
    "BranchSwitch",
    "inverse_kinematics",
    "inverse_kinematics_along",
    "DEFAULT_TOLERANCE",
]
