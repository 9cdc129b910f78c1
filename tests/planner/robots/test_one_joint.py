"""One-joint robots (issue 23, item 4): the Jacobians are (6, 1) and (k, 1) arrays, never (6,), so a plan with the robot
(its task_space report), the task kinematics and the inverse kinematics work; values against finite differences of forward()."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.errors import InvalidProblem
from planner.robots import inverse_kinematics, robot_from_spec

REVOLUTE = {"dh": {"joints": [{"type": "revolute", "a": 1.0}]}}
PRISMATIC = {"dh": {"joints": [{"type": "prismatic", "alpha": 0.5, "position": [-1, 2]}]}}
URDF = {
    "urdf": '<robot name="one"><link name="base"/><link name="arm"/><joint name="turn" type="revolute"><parent link="base"/>'
    '<child link="arm"/><origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.1"/><axis xyz="0 1 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/>'
    '</joint><link name="tool"/><joint name="flange" type="fixed"><parent link="arm"/><child link="tool"/><origin xyz="0.5 0 0"/></joint></robot>',
    "tip": "tool",
}
SPECS = {"dh revolute": REVOLUTE, "dh prismatic": PRISMATIC, "urdf revolute": URDF}


def finite_difference_jacobian(robot, q: float, h: float = 1e-6) -> np.ndarray:
    """(6, 1) from forward(): the tip's linear velocity and the angular velocity vee(dR/dq R^T), central differences."""
    plus, minus = robot.forward([q + h]), robot.forward([q - h])
    linear = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
    spin = (plus[:3, :3] - minus[:3, :3]) / (2 * h) @ robot.forward([q])[:3, :3].T
    return np.concatenate([linear, [spin[2, 1], spin[0, 2], spin[1, 0]]]).reshape(6, 1)


@pytest.mark.parametrize("name", SPECS)
def test_the_jacobian_of_a_one_joint_robot_is_6_by_1_and_matches_forward(name):
    robot = robot_from_spec(SPECS[name])
    assert robot.dof == 1
    for q in (-0.7, 0.2, 1.1):
        jacobian = robot.jacobian([q])
        assert jacobian.shape == (6, 1)
        assert np.abs(jacobian - finite_difference_jacobian(robot, q)).max() < 1e-8
        assert robot.task_jacobian([q], "position").shape == (3, 1) and robot.task_jacobian([q], "pose").shape == (6, 1)
        h, rate = 1e-6, 0.8
        derivative = robot.jacobian_derivative([q], [rate])
        assert derivative.shape == (6, 1)
        assert np.abs(derivative - (robot.jacobian([q + h * rate]) - robot.jacobian([q - h * rate])) / (2 * h)).max() < 1e-7
        assert robot.task_jacobian_derivative([q], [rate], "position").shape == (3, 1)
        assert robot.singular_values([q], "position").shape == (1,)


def test_a_plan_with_a_one_joint_robot_reports_its_task_space():
    """The tip of the 1 m revolute link is (cos q, sin q, 0), so its velocity is q' (-sin q, cos q, 0)."""
    body = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [[0], [0.5], [0.2]], "robot": REVOLUTE, "samples": 7}
    out = planner.plan(body)
    q = np.array(out["samples"]["position"])[:, 0]
    velocity = np.array(out["samples"]["velocity"])[:, 0]
    task = out["task_space"]
    assert task["task"] == "planar_position"  # a planar robot: rows vx, vy
    assert np.abs(np.array(task["position"]) - np.column_stack([np.cos(q), np.sin(q), 0 * q])).max() < 1e-12
    assert np.abs(np.array(task["velocity"]) - np.column_stack([-np.sin(q), np.cos(q)]) * velocity[:, None]).max() < 1e-12
    assert task["singularity"]["sigma_min"] == pytest.approx(1.0, abs=1e-12)  # |J| = the link length, everywhere


def test_a_plan_with_a_one_joint_prismatic_or_urdf_robot_reports_its_task_space():
    for spec in (PRISMATIC, URDF):
        out = planner.plan({"method": "cubic_spline", "times": [0, 1], "positions": [[0.1], [0.4]], "robot": spec, "samples": 3})
        robot = robot_from_spec(spec)
        q, v = np.array(out["samples"]["position"])[:, 0], np.array(out["samples"]["velocity"])[:, 0]
        expected = [robot.forward([qk])[:3, 3] for qk in q]
        assert np.abs(np.array(out["task_space"]["position"]) - expected).max() < 1e-12
        assert out["task_space"]["task"] == "pose"  # twist rows vx, vy, vz, wx, wy, wz
        speeds = [finite_difference_jacobian(robot, qk)[:, 0] * vk for qk, vk in zip(q, v)]
        assert np.abs(np.array(out["task_space"]["velocity"]) - speeds).max() < 1e-8


def test_the_task_kinematics_and_the_inverse_kinematics_of_a_one_joint_robot():
    """The DH prismatic row d = q moves the tip along the base z axis at unit rate: q' = z', q'' = z''."""
    from planner.task.kinematics import joint_derivatives

    robot = robot_from_spec(PRISMATIC)
    q = np.array([[0.1], [0.3], [0.5]])
    rates, accelerations = np.array([[0, 0, 0.2], [0, 0, -0.4], [0, 0, 1.0]]), np.array([[0, 0, 1.5], [0, 0, 0], [0, 0, -2.0]])
    velocity, acceleration, sigma = joint_derivatives(robot, "position", q, rates, accelerations)
    assert velocity.shape == acceleration.shape == (3, 1) and sigma.shape == (3,)
    assert np.abs(velocity[:, 0] - rates[:, 2]).max() < 1e-12 and np.abs(acceleration[:, 0] - accelerations[:, 2]).max() < 1e-12
    assert np.abs(sigma - 1.0).max() < 1e-12
    found = inverse_kinematics(robot, [0.0, 0.0, 0.35], "position", [0.0])
    assert found.converged and found.q.tolist() == pytest.approx([0.35], abs=1e-9)


@pytest.mark.parametrize("mapping", ["pointwise", "joint_spline"])
def test_a_task_plan_with_a_one_joint_robot_is_a_422_not_a_500(mapping):
    """One joint cannot follow any task space in general (planner.task refuses it); the original answered a 500 (the
    (6,) Jacobian) for a path it could follow."""
    body = {
        "robot": PRISMATIC,
        "task_space": "position",
        "path": {"type": "line", "start": [0, 0, 0.1], "goal": [0, 0, 0.6]},
        "timing": {"duration": 2},
        "mapping": mapping,
        "initial_configuration": [0.0],
        "samples": 5,
    }
    with pytest.raises(InvalidProblem) as caught:
        planner.task_plan(body)
    assert tuple(caught.value.errors[0]["loc"]) == ("task_space",) and "1 joint cannot follow (x, y, z)" in caught.value.message
