"""Robot kinematics on Pinocchio: DH-built models against the same robots written as URDF, Jacobians and their time
variation against central finite differences of forward kinematics, the seed formulas of the planar robots."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from planner.robots import CATALOGUE, TASKS, Robot, catalogue_robot
from planner.robots.schema import parse_robot_spec, pose_matrix

ROBOTS = list(CATALOGUE)


def _origin(matrix: np.ndarray) -> str:
    """A URDF <origin> for a 4x4 pose: xyz, then URDF's fixed-axis rpy (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    xyz = " ".join(repr(float(v)) for v in matrix[:3, 3])
    rpy = " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(matrix[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def urdf_from_dh(spec: dict) -> str:
    """A DH robot spec written as URDF from its DH rows, independently of ``Robot._build_dh``.

    Per row, two fixed joints carry the row's constants (standard: after the moving joint, Tz(d) Rz(theta) then
    Tx(a) Rx(alpha); modified: before it, Tx(a) Rx(alpha) then Tz(d) Rz(theta)), and the moving joint is a revolute
    or prismatic joint about z with an identity origin. Base and tool are fixed joints too."""
    entry = parse_robot_spec(spec)
    rows = entry.dh.joints
    links = ['<link name="world"/>']
    joints = []
    counter = iter(range(10_000))

    def fixed(parent: str, origin: str) -> str:
        child = f"fixed_link_{next(counter)}"
        links.append(f'<link name="{child}"/>')
        joints.append(f'<joint name="{child}_joint" type="fixed"><parent link="{parent}"/><child link="{child}"/>{origin}</joint>')
        return child

    parent = fixed("world", _origin(pose_matrix(entry.base)))
    for i, row in enumerate(rows):
        constant_theta = row.offset if row.type == "revolute" else float(row.theta or 0.0)
        constant_d = float(row.d or 0.0) if row.type == "revolute" else row.offset
        twist = f'<origin xyz="{row.a!r} 0 0" rpy="{row.alpha!r} 0 0"/>'
        screw = f'<origin xyz="0 0 {constant_d!r}" rpy="0 0 {constant_theta!r}"/>'
        if entry.dh.convention == "modified":
            parent = fixed(parent, twist)
            parent = fixed(parent, screw)
        child = f"link_{i + 1}"
        links.append(f'<link name="{child}"/>')
        kind = "revolute" if row.type == "revolute" else "prismatic"
        joints.append(
            f'<joint name="joint_{i + 1}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            '<origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="1" velocity="1"/></joint>'
        )
        parent = child
        if entry.dh.convention == "standard":
            parent = fixed(parent, screw)
            parent = fixed(parent, twist)
    links.append('<link name="tip"/>')
    joints.append(f'<joint name="tip_joint" type="fixed"><parent link="{parent}"/><child link="tip"/>{_origin(pose_matrix(entry.tool))}</joint>')
    return '<robot name="from_dh">' + "".join(links) + "".join(joints) + "</robot>"


def random_configurations(robot: Robot, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([robot._random_configuration(rng) for _ in range(count)])


@pytest.mark.parametrize("name", ROBOTS)
def test_dh_model_and_the_same_robot_as_urdf_agree_to_1e_12(name):
    dh = catalogue_robot(name)
    urdf = Robot.from_urdf(urdf_from_dh(dh.dh.model_dump(exclude_none=True)), "tip")
    assert urdf.dof == dh.dof and urdf.joint_types == dh.joint_types
    for q in random_configurations(dh, 50):
        assert np.abs(urdf.forward(q) - dh.forward(q)).max() < 1e-12
        assert np.abs(urdf.jacobian(q) - dh.jacobian(q)).max() < 1e-12


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_random_dh_tables_and_their_urdf_agree_to_1e_12(convention):
    rng = np.random.default_rng(7 if convention == "standard" else 8)
    for _ in range(5):
        rows = []
        for _ in range(int(rng.integers(1, 8))):
            kind = str(rng.choice(["revolute", "prismatic"]))
            row = {"type": kind, "a": float(rng.uniform(-1, 1)), "alpha": float(rng.uniform(-math.pi, math.pi)), "offset": float(rng.uniform(-1, 1))}
            row["d" if kind == "revolute" else "theta"] = float(rng.uniform(-1, 1))
            rows.append(row)
        spec = {
            "dh": {"convention": convention, "joints": rows},
            "base": {"position": rng.uniform(-1, 1, 3).tolist(), "rpy": rng.uniform(-3, 3, 3).tolist()},
            "tool": {"position": rng.uniform(-1, 1, 3).tolist(), "rpy": rng.uniform(-3, 3, 3).tolist()},
        }
        dh = Robot.from_dh(spec["dh"], tool=spec["tool"], base=spec["base"])
        urdf = Robot.from_urdf(urdf_from_dh(spec), "tip")
        for q in random_configurations(dh, 20):
            assert np.abs(urdf.forward(q) - dh.forward(q)).max() < 1e-12


def test_rpr_model_is_seed_002_equation_13():
    """x = L cos(q1 + q3) + q2 sin q1, y = L sin(q1 + q3) - q2 cos q1, phi = q1 + q3 (L = 1), and eq. (14)'s Jacobian."""
    robot = catalogue_robot("rpr-planar")
    for q1, q2, q3 in random_configurations(robot, 20):
        expected = [math.cos(q1 + q3) + q2 * math.sin(q1), math.sin(q1 + q3) - q2 * math.cos(q1), q1 + q3]
        value = robot.task_value([q1, q2, q3], "planar", previous=expected)
        assert np.abs(value - expected).max() < 1e-12
        jacobian = [
            [-math.sin(q1 + q3) + q2 * math.cos(q1), math.sin(q1), -math.sin(q1 + q3)],
            [math.cos(q1 + q3) + q2 * math.sin(q1), -math.cos(q1), math.cos(q1 + q3)],
            [1, 0, 1],
        ]
        assert np.abs(robot.task_jacobian([q1, q2, q3], "planar") - jacobian).max() < 1e-12


def test_planar_robots_match_their_seed_formulas():
    """pr-planar: p = (q1 + L cos q2, L sin q2), phi = q2 (seed 004); rp-planar: p = q2 (cos q1, sin q1) (seed 003);
    3r-planar: p = sum l_i cos(q1 + .. + q_i), phi = q1 + q2 + q3 (seed 003 eq. 6)."""
    pr, rp, three = catalogue_robot("pr-planar"), catalogue_robot("rp-planar"), catalogue_robot("3r-planar")
    for q1, q2 in random_configurations(pr, 10):
        assert np.abs(pr.task_value([q1, q2], "planar", previous=[0, 0, q2]) - [q1 + math.cos(q2), math.sin(q2), q2]).max() < 1e-12
    for q1, q2 in random_configurations(rp, 10):
        assert np.abs(rp.task_value([q1, q2], "planar", previous=[0, 0, q1]) - [q2 * math.cos(q1), q2 * math.sin(q1), q1]).max() < 1e-12
    for q in random_configurations(three, 10):
        angles = np.cumsum(q)
        expected = [0.5 * math.cos(angles[0]) + 0.5 * math.cos(angles[1]) + 0.25 * math.cos(angles[2])]
        expected.append(0.5 * math.sin(angles[0]) + 0.5 * math.sin(angles[1]) + 0.25 * math.sin(angles[2]))
        assert np.abs(three.task_value(q, "planar", previous=[0, 0, angles[2]]) - [*expected, angles[2]]).max() < 1e-12


def _tasks(robot: Robot) -> list[str]:
    return [task for task in TASKS if robot.planar or task in ("position", "pose")]


def _finite_difference_jacobian(robot: Robot, q: np.ndarray, task: str, step: float = 1e-6) -> np.ndarray:
    """Central differences of forward kinematics; pose: linear rows from p, angular rows from log3(R(q + h) R(q - h)^T) / 2h."""
    columns = []
    for j in range(robot.dof):
        offset = np.zeros(robot.dof)
        offset[j] = step
        ahead, behind = robot.forward(q + offset), robot.forward(q - offset)
        linear = (ahead[:3, 3] - behind[:3, 3]) / (2 * step)
        angular = pin.log3(ahead[:3, :3] @ behind[:3, :3].T) / (2 * step)
        columns.append(np.concatenate([linear, angular]))
    full = np.array(columns).T
    return full[list(TASKS[task])]


@pytest.mark.parametrize("name", ROBOTS)
def test_task_jacobians_match_central_finite_differences(name):
    robot = catalogue_robot(name)
    for q in random_configurations(robot, 10, seed=1):
        for task in _tasks(robot):
            analytic = robot.task_jacobian(q, task)
            numeric = _finite_difference_jacobian(robot, q, task)
            assert analytic.shape == (len(TASKS[task]), robot.dof)
            assert np.abs(analytic - numeric).max() <= 1e-6 * max(1.0, np.abs(numeric).max())
            if task == "planar":  # and against the planar task value's own differences (phi unwrapped)
                h = 1e-6
                value_columns = [
                    (
                        robot.task_value(q + h * e, task, previous=robot.task_value(q, task))
                        - robot.task_value(q - h * e, task, previous=robot.task_value(q, task))
                    )
                    / (2 * h)
                    for e in np.eye(robot.dof)
                ]
                assert np.abs(analytic - np.array(value_columns).T).max() < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_jacobian_derivative_matches_finite_differences_of_the_jacobian_along_dq(name):
    """dJ/dt along dq = (J(q + h dq) - J(q - h dq)) / 2h, and the tip's acceleration J ddq + Jdot dq matches
    second differences of forward kinematics along q(t) = q + dq t + ddq t^2 / 2."""
    robot = catalogue_robot(name)
    rng = np.random.default_rng(2)
    for q in random_configurations(robot, 10, seed=2):
        dq = rng.normal(size=robot.dof)
        h = 1e-6
        numeric = (robot.jacobian(q + h * dq) - robot.jacobian(q - h * dq)) / (2 * h)
        analytic = robot.jacobian_derivative(q, dq)
        assert np.abs(analytic - numeric).max() <= 1e-6 * max(1.0, np.abs(numeric).max())
        for task in _tasks(robot):
            assert np.abs(robot.task_jacobian_derivative(q, dq, task) - analytic[list(TASKS[task])]).max() == 0.0
        ddq = rng.normal(size=robot.dof)
        k = 1e-4
        path = [robot.forward(q + dq * t + ddq * t * t / 2)[:3, 3] for t in (-k, 0.0, k)]
        acceleration = (path[0] - 2 * path[1] + path[2]) / (k * k)
        predicted = robot.jacobian(q)[:3] @ ddq + analytic[:3] @ dq
        assert np.abs(predicted - acceleration).max() <= 1e-5 * max(1.0, np.abs(acceleration).max())


def test_singular_values_show_the_pr_robot_singularity_at_q2_pi_over_2():
    robot = catalogue_robot("pr-planar")
    singular = robot.singular_values([0.3, math.pi / 2], "planar_position")
    regular = robot.singular_values([0.3, 0.7], "planar_position")
    assert singular[0] > 0.5 and singular[1] < 1e-15
    assert regular[1] > 0.1


def _dh_matrix(convention: str, a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """The DH link transform written out: standard Rz(theta) Tz(d) Tx(a) Rx(alpha); modified Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    if convention == "standard":
        return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


@pytest.mark.parametrize("name", ["panda", "ur5e", "rpr-planar", "pr-planar"])
def test_dh_frames_are_the_products_of_the_link_transforms(name):
    """Frame dh_frame_i at q is base A_1(q_1) ... A_i(q_i) (the textbook matrices), and the tip adds the tool."""
    robot = catalogue_robot(name)
    spec = robot.dh
    for q in random_configurations(robot, 5, seed=4):
        poses = {frame["name"]: np.array(frame["pose"]) for frame in robot.frames(q)}
        pose = pose_matrix(spec.base)
        assert np.abs(poses["dh_frame_0"] - pose).max() < 1e-12
        for i, (row, value) in enumerate(zip(spec.dh.joints, q)):
            theta = value + row.offset if row.type == "revolute" else float(row.theta or 0.0)
            d = float(row.d or 0.0) if row.type == "revolute" else value + row.offset
            pose = pose @ _dh_matrix(spec.dh.convention, row.a, row.alpha, d, theta)
            assert np.abs(poses[f"dh_frame_{i + 1}"] - pose).max() < 1e-12
        assert np.abs(robot.forward(q) - pose @ pose_matrix(spec.tool)).max() < 1e-12
