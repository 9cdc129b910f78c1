"""Robots: serial robot models on Pinocchio (DH table, URDF or catalogue), task-space kinematics, inverse kinematics.

    >>> from planner.robots import catalogue_robot, inverse_kinematics, robot_from_spec
    >>> robot = catalogue_robot("rpr-planar")                      # seed 002's RPR robot (L = 1 m, q2 >= 0)
    >>> robot.task_value([1.3641, 2.4943, -2.0239], "planar")      # x, y [m], phi [rad]
    >>> robot.task_jacobian([1.3641, 2.4943, -2.0239], "planar")   # rows vx, vy, wz
    >>> inverse_kinematics(robot, [3.2313, -1.125, -0.6599], "planar", [1, 2, -2]).q
    >>> robot_from_spec({"dh": {"convention": "modified", "joints": [...]}, "tool": {"position": [0, 0, 0.1]}})

Kinematics (forward, Jacobian, its time derivative, URDF parsing) come from Pinocchio; ``planner.robots.ik`` is a
damped least-squares iteration on its Jacobian. Units: metres, radians, seconds.

To add a robot to the catalogue: write ``planner/robots/catalogue/<name>.json`` (name, title, source, a DH
``robot`` spec with its limits, ``sources`` per number); for a closed-form IK (optional), add its function to
``closed_form.CLOSED_FORMS`` and ``closed_form.TASK_OF`` and name it in the file's ``closed_form``; list it in
``tests/planner/robots/test_catalogue.py`` and ``docs/task-space.md``. ``catalogue.py`` reads the folder: no code lists robots.
"""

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
from .jacobians import PLANAR_TASKS, TASK_VALUE_SIZE, TASKS
from .model import Robot
from .schema import RobotSpec, parse_robot_spec, pose_matrix, urdf_builds_deferred, urdf_deferred
from .targets import task_error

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
    "task_error",
    "DEFAULT_TOLERANCE",
]
