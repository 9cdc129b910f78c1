"""planner.task: task-space plans against the seeds' worked values, finite differences and forward kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import planner
import problems
from planner.errors import InvalidProblem, Unreachable
from planner.robots import catalogue_robot
from planner.task import task_plan
from planner.task.orientation import Geodesic

L = 1.0
A, B = np.array([5.2, 1.5]), np.array([2.2, -2.5])
ALPHA_A, ALPHA_B = math.radians(-60), math.radians(30)
PHI_OFFSET = math.atan2(4, 3) - math.pi / 2  # seed 002 eq. (15): phi = alpha - 36.87 deg


def seed_002_body(**extra) -> dict:
    return {
        "robot": "rpr-planar",
        "task_space": "planar",
        "path": {"type": "line", "start": [*A, ALPHA_A + PHI_OFFSET], "goal": [*B, ALPHA_B + PHI_OFFSET]},
        "timing": {"duration": 2, "start_speed": {"linear": 2.5, "angular": math.radians(45)}},
        "initial_configuration": [2.0, 5.9, -3.7],
        **extra,
    }


def seed_002_at(tau: float):
    """Seed 002 eqs. (10), (11), (14), (18) at normalized time tau: (s, q, J, r', q')."""
    s = 3 * tau**5 - 7 * tau**4 + 4 * tau**3 + tau
    rate = 0.5 * (15 * tau**4 - 28 * tau**3 + 12 * tau**2 + 1)
    p = A + (B - A) * s
    phi = ALPHA_A + (ALPHA_B - ALPHA_A) * s + PHI_OFFSET
    wx, wy = p[0] - L * math.cos(phi), p[1] - L * math.sin(phi)
    q1, q2 = math.atan2(wx, -wy), math.hypot(wx, wy)
    q3 = phi - q1
    jacobian = np.array(
        [
            [-L * math.sin(q1 + q3) + q2 * math.cos(q1), math.sin(q1), -L * math.sin(q1 + q3)],
            [L * math.cos(q1 + q3) + q2 * math.sin(q1), -math.cos(q1), L * math.cos(q1 + q3)],
            [1.0, 0.0, 1.0],
        ]
    )
    task_velocity = np.array([*(B - A) * rate, (ALPHA_B - ALPHA_A) * rate])
    return s, np.array([q1, q2, q3]), jacobian, task_velocity, np.linalg.solve(jacobian, task_velocity)


def test_seed_002_at_half_time_reproduces_the_joint_position_and_velocity():
    plan = planner.task_plan(seed_002_body(samples=3))
    _, q, jacobian, task_velocity, joint_velocity = seed_002_at(0.5)
    assert plan.times[1] == 1.0
    np.testing.assert_allclose(plan.joints.position[1], q, atol=1e-10)
    np.testing.assert_allclose(plan.joints.position[1], [1.3641, 2.4943, -2.0239], atol=5e-5)  # as the seed prints them
    np.testing.assert_allclose(plan.joints.velocity[1], joint_velocity, atol=1e-10)
    np.testing.assert_allclose(plan.joints.velocity[1], [-1.7125, -2.0145, 2.8415], atol=5e-5)
    np.testing.assert_allclose(plan.target.velocity[1], task_velocity, atol=1e-12)
    np.testing.assert_allclose(task_velocity, [-2.15625, -2.875, 1.1290], atol=5e-5)
    robot = catalogue_robot("rpr-planar")
    np.testing.assert_allclose(robot.task_jacobian(plan.joints.position[1], "planar"), jacobian, atol=1e-10)
    np.testing.assert_allclose(jacobian, [[1.1250, 0.9787, 0.6130], [3.2313, -0.2053, 0.7901], [1, 0, 1]], atol=5e-5)


def test_seed_002_q2_stays_non_negative_and_the_branch_is_unique():
    plan = task_plan(seed_002_body(samples=101))
    assert plan.joints.position[:, 1].min() > 0
    assert plan.ik.branch_switches == []
    for k in (0, 25, 75, 100):
        tau = plan.times[k] / 2
        np.testing.assert_allclose(plan.joints.position[k], seed_002_at(tau)[1], atol=1e-9)


def test_pointwise_velocity_and_acceleration_match_finite_differences_of_the_ik_samples():
    plan = task_plan(seed_002_body(samples=4001))
    t, q = plan.times, plan.joints.position
    h = t[1] - t[0]
    velocity = (q[2:] - q[:-2]) / (2 * h)
    acceleration = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
    scale_v, scale_a = np.abs(plan.joints.velocity).max(), np.abs(plan.joints.acceleration).max()
    assert np.abs(velocity - plan.joints.velocity[1:-1]).max() < 1e-5 * scale_v
    assert np.abs(acceleration - plan.joints.acceleration[1:-1]).max() < 1e-4 * scale_a
    # and the achieved task velocity J q' is the target's
    np.testing.assert_allclose(plan.achieved.velocity, plan.target.velocity, atol=1e-9)
    np.testing.assert_allclose(plan.achieved.acceleration, plan.target.acceleration, atol=1e-8)


def test_every_pointwise_result_meets_the_task_to_1e_9():
    bodies = [
        seed_002_body(samples=201),
        {
            "robot": "panda",
            "task_space": "pose",
            "path": {
                "type": "line",
                "start": {"position": [0.45, -0.2, 0.4], "orientation": {"quaternion": [1, 0, 0, 0]}},
                "goal": {"position": [0.45, 0.2, 0.5], "orientation": {"euler": [180, 0, 30], "sequence": "xyz", "degrees": True}},
            },
            "timing": {"duration": 2},
            "initial_configuration": [0, -0.3, 0, -2.2, 0, 2.0, 0.785],
            "samples": 201,
        },
        {
            "robot": "3r-planar",
            "task_space": "planar",
            "path": {"type": "line", "start": [0.6, 0.3, 0.2], "goal": [0.3, 0.6, 1.2]},
            "timing": {"duration": 1},
        },
    ]
    for body in bodies:
        plan = task_plan(body)
        error = plan.task_error()
        assert error["position"] <= 1e-9 and error["orientation"] <= 1e-9, (body["robot"], error)
        # independently: forward kinematics of each sample against the target pose
        robot = catalogue_robot(body["robot"])
        for k in range(0, plan.times.size, 20):
            placement = robot.placement(plan.joints.position[k])
            assert np.linalg.norm(placement.translation[: plan.target.position.shape[1]] - plan.target.position[k]) <= 1e-9
            if plan.target.rotation is not None:
                relative = Rotation.from_matrix(plan.target.rotation[k].T @ placement.rotation)
                assert relative.magnitude() <= 1e-9


def seed_004_body(**extra) -> dict:
    return {
        "robot": "pr-planar",
        "task_space": "position",
        "path": {"type": "waypoints", "times": [0, 2, 4], "poses": [[0, 1, 0], [1.5, 0.25, 0], [3, 1, 0]]},
        "mapping": "joint_spline",
        **extra,
    }


def test_seed_004_joint_spline_through_the_ik_configurations():
    plan = task_plan(seed_004_body(samples=41))
    knots = plan.joint_plan.trajectory.knot_states(2)
    np.testing.assert_allclose(knots[0], [[0, math.pi / 2], [1.5 - math.sqrt(15) / 4, math.atan2(1, math.sqrt(15))], [3, math.pi / 2]], atol=1e-12)
    np.testing.assert_allclose(knots[1][1], [3 / (2 * 4) * 3, 0.0], atol=1e-12)  # v_m = 3 (q_g - q_s) / (2 T) = (1.125, 0)
    events = plan.singularity["events"]
    assert [e["time"] for e in events] == [0.0, 4.0]  # start and goal: q2 = pi/2, rank J = 1
    assert plan.singularity["sigma_min"] < 1e-12
    response = plan.response()
    assert response["joint_plan"]["segments"][0]["degree"] == 3 and response["peaks_from"] == "exact"
    assert response["task_error"]["position"] < 1e-12
    # the spline leaves the Cartesian path between the knots: reported, not hidden
    assert response["task_error"]["path_deviation"]["position"] > 1e-3


def test_seed_004_orientation_geodesic_and_constant_angular_speed_duration():
    start = Rotation.from_euler("YXY", [45, -45, 120], degrees=True).as_matrix()
    phi = math.pi / 3
    goal = np.array([[0, math.sin(phi), math.cos(phi)], [0, math.cos(phi), -math.sin(phi)], [-1, 0, 0]])
    geodesic = Geodesic(start, goal)
    np.testing.assert_allclose(geodesic.axis, [0.5170, -0.3752, 0.7694], atol=5e-5)
    assert geodesic.angle == pytest.approx(1.83, abs=5e-3)
    np.testing.assert_allclose(start, [[-0.7866, -0.5, 0.3624], [-0.6124, 0.7071, -0.3536], [-0.0795, -0.5, -0.8624]], atol=5e-5)
    body = {
        "robot": "ur5e",
        "task_space": "pose",
        "path": {
            "type": "line",
            "start": {"position": [0.4, 0.2, 0.4], "orientation": {"euler": [45, -45, 120], "sequence": "YXY", "degrees": True}},
            "goal": {"position": [0.4, 0.2, 0.4], "orientation": {"matrix": goal.tolist()}},
        },
        "timing": {"law": "linear", "speed": {"angular": 1.1}},
        "initial_configuration": [0.3, -1.2, 1.5, -1.5, -1.5, 0.5],
        "samples": 51,
    }
    plan = task_plan(body)
    assert plan.duration == pytest.approx(geodesic.angle / 1.1, rel=1e-12)
    assert plan.duration == pytest.approx(1.6636, abs=5e-4)
    omega = plan.target.angular_velocity
    np.testing.assert_allclose(omega, np.tile(1.1 * geodesic.world_axis, (51, 1)), atol=1e-12)  # constant, about r' in the world
    np.testing.assert_allclose(plan.achieved.velocity, plan.target.velocity, atol=1e-8)
    assert plan.task_error()["orientation"] <= 1e-9


def test_unreachable_line_names_the_first_time_out_of_reach():
    body = {
        "robot": "pr-planar",
        "task_space": "position",
        "path": {"type": "line", "start": [0, 0.5, 0], "goal": [1, 1.5, 0]},
        "timing": {"duration": 2},
        "samples": 201,
    }
    with pytest.raises(Unreachable) as raised:
        task_plan(body)
    error = raised.value.errors[0]
    times = np.linspace(0, 2, 201)
    tau = times / 2
    y = 0.5 + (6 * tau**5 - 15 * tau**4 + 10 * tau**3)  # the rest-to-rest quintic
    first = times[np.flatnonzero(y > L + 1e-9)[0]]
    assert error["time"] == pytest.approx(first, abs=1e-12)
    assert "unreachable" in error["msg"] and f"t = {first:.9g} s" in error["msg"]
    assert error["residual"] > 1e-6


RP_THROUGH_ITS_BASE = {
    "robot": "rp-planar",
    "task_space": "position",
    "path": {"type": "line", "start": [-math.sqrt(0.5), -math.sqrt(0.5), 0], "goal": [math.sqrt(0.5), math.sqrt(0.5), 0]},
    "timing": {"duration": 3},
    "limits": {"position": [[-10, 10], [0, 10]]},
    "samples": 100,
}
"""The RP robot with q2 >= 0 on a line through its base (at t = 1.5 s): q1 must turn by pi there."""


def test_a_branch_switch_forced_by_position_limits_is_reported():
    # the RP robot with q2 >= 0 crossing its base: q1 must turn by pi at the origin
    body = dict(RP_THROUGH_ITS_BASE)
    plan = task_plan(body)
    switches = plan.ik.branch_switches
    assert len(switches) == 1 and switches[0].joint == 0
    assert switches[0].jump == pytest.approx(math.pi, abs=1e-6)
    assert 1.4 < switches[0].time < 1.6
    assert plan.response()["ik"]["branch_switches"][0]["joint"] == 0


def test_time_scaling_under_task_limits_and_apply():
    limit = 2.0
    plan = task_plan(seed_002_body(samples=2001, task_limits={"linear_velocity": limit}))
    tau = np.linspace(0, 1, 2001)
    speed = 5 * 0.5 * (15 * tau**4 - 28 * tau**3 + 12 * tau**2 + 1)  # |B - A| ds/dt, eq. (11)
    scaling = plan.time_scaling
    assert scaling["binding"]["quantity"] == "linear_velocity"
    assert scaling["factor"] == pytest.approx(speed.max() / limit, rel=1e-9)
    assert plan.limits_check["satisfied"] is False
    applied = task_plan(seed_002_body(samples=2001, task_limits={"linear_velocity": limit}, time_scaling="apply"))
    assert applied.duration == pytest.approx(2 * scaling["factor"], rel=1e-12)
    assert applied.task_peaks["linear_velocity"][0] == pytest.approx(limit, rel=1e-9)
    assert applied.limits_check["satisfied"] is True and applied.time_scaling["applied"] is True


def test_joint_limits_from_the_robot_are_checked():
    body = {
        "robot": "rp-planar",
        "task_space": "position",
        "path": {"type": "line", "start": [1.0, -1.0, 0], "goal": [1.0, 1.0, 0]},
        "timing": {"duration": 0.5},
        "initial_configuration": [-0.7, 1.4],
        "samples": 201,
    }
    plan = task_plan(body)
    robot = catalogue_robot("rp-planar")
    velocity_ratio = np.abs(plan.joints.velocity).max(axis=0) / robot.velocity_limits
    assert plan.limits_check["satisfied"] is False
    assert {v["quantity"] for v in plan.limits_check["violations"]} >= {"velocity"}
    k = plan.time_scaling["factor"]
    assert k >= velocity_ratio.max() - 1e-12


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"robot": "no-such-robot"}, "robot"),
        ({"robot": {"dh": {"joints": [{"type": "revolute", "length": 1}]}}}, "robot"),
        ({"robot": "panda", "initial_configuration": None}, "task_space"),
        ({"initial_configuration": [0.0, 1.0]}, "initial_configuration"),
    ],
)
def test_bad_input_names_the_field(change, field):
    with pytest.raises(InvalidProblem) as raised:
        task_plan({**seed_002_body(), **change})
    assert field in ".".join(map(str, raised.value.errors[0]["loc"])) or field in raised.value.message


def test_a_redundant_robot_velocities_integrate_to_its_ik_samples():
    # Panda (7 joints, 6 task rows): q' = J^+ r' + N (the IK path's self-motion), so the samples and their
    # derivatives agree (central differences, second order) and J q' is the task velocity exactly
    errors = []
    for samples in (1001, 2001):
        plan = task_plan({**problems.body("panda-task-line"), "samples": samples})
        h, q = plan.times[1] - plan.times[0], plan.joints.position
        errors.append(np.abs((q[2:] - q[:-2]) / (2 * h) - plan.joints.velocity[1:-1]).max())
        np.testing.assert_allclose(plan.achieved.velocity, plan.target.velocity, atol=1e-12)
        np.testing.assert_allclose(plan.achieved.acceleration, plan.target.acceleration, atol=1e-10)
    assert errors[0] < 1e-5 * np.abs(plan.joints.velocity).max()
    assert errors[1] < errors[0] / 3  # converges as h^2 (x 1/4 per halving), not a constant offset


def test_position_task_of_a_planar_robot_uses_its_plane():
    body = {
        "robot": "rpr-planar",
        "task_space": "position",
        "path": {"type": "line", "start": [5.2, 1.5, 0], "goal": [2.2, -2.5, 0]},
        "timing": {"duration": 2},
    }
    body["initial_configuration"] = [2.0, 5.9, -3.7]
    plan = task_plan(body)
    assert plan.task == "planar_position"
    # x, y only (the z row of a planar robot's Jacobian is zero): 2 x 3, sigma_min > 0, no spurious singular event
    assert plan.singularity["events"] == [] and plan.sigma.min() > 0.1
    assert plan.task_error()["position"] <= 1e-9
    with pytest.raises(InvalidProblem, match="plane"):
        task_plan({**body, "path": {"type": "line", "start": [5.2, 1.5, 0.5], "goal": [2.2, -2.5, 0.5]}})


@pytest.mark.parametrize("joint_spline", [{"method": "cubic_spline"}, {"method": "via_points", "options": {"degree": 5}}])
def test_pose_waypoints_joint_spline_meets_every_waypoint(joint_spline):
    poses = [
        {"position": [0.45, -0.2, 0.4], "orientation": {"quaternion": [1, 0, 0, 0]}},
        {"position": [0.5, 0.0, 0.45], "orientation": {"euler": [180, 10, 20], "sequence": "xyz", "degrees": True}},
        {"position": [0.45, 0.2, 0.4], "orientation": {"matrix": [[1, 0, 0], [0, -1, 0], [0, 0, -1]]}},
    ]
    body = {
        "robot": "panda",
        "task_space": "pose",
        "path": {"type": "waypoints", "times": [0, 1, 2.5], "poses": poses},
        "mapping": "joint_spline",
        "joint_spline": joint_spline,
        "initial_configuration": [0, -0.3, 0, -2.2, 0, 2.0, 0.785],
        "samples": 51,
    }
    plan = task_plan(body)
    robot = catalogue_robot("panda")
    expected = [
        Rotation.from_quat([1, 0, 0, 0]).as_matrix(),
        Rotation.from_euler("xyz", [180, 10, 20], degrees=True).as_matrix(),
        np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1.0]]),
    ]
    for t, pose, rotation in zip([0, 1, 2.5], poses, expected):
        frame = robot.forward(plan.joint_plan.trajectory(np.array([float(t)]), 0)[0])
        np.testing.assert_allclose(frame[:3, 3], pose["position"], atol=1e-9)
        assert Rotation.from_matrix(rotation.T @ frame[:3, :3]).magnitude() < 1e-9
    assert plan.joint_plan.trajectory(np.array([0.0, 2.5]), 1) == pytest.approx(np.zeros((2, 7)), abs=1e-9)  # rest at both ends


@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_without_an_initial_configuration_the_first_pose_is_still_found(robot):
    """From the middle of the position ranges (Panda's zero configuration sits on its joint-4 limit, where the
    iteration stalls at 0.19 m) and random restarts: the plan reaches every pose, checked by forward kinematics."""
    body = {
        "robot": robot,
        "task_space": "position",
        "path": {"type": "line", "start": [0.4, 0, 0.4], "goal": [0.4, 0.2, 0.4]},
        "timing": {"duration": 2},
    }
    plan = task_plan(body)
    model = catalogue_robot(robot)
    checked = 0
    for t in np.linspace(0, 2, 11):
        k = int(np.argmin(np.abs(plan.joints.time - t)))
        s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5  # the default rest-to-rest quintic timing law
        expected = np.array([0.4, 0.2 * s, 0.4])
        if abs(plan.joints.time[k] - t) < 1e-12:
            assert np.allclose(model.forward(plan.joints.position[k])[:3, 3], expected, atol=1e-9)
            checked += 1
    assert checked == 11
    lower, upper = model.position_limits[:, 0], model.position_limits[:, 1]
    assert np.all(plan.joints.position >= lower - 1e-12) and np.all(plan.joints.position <= upper + 1e-12)


PANDA_LINE_NEAR_A_LIMIT = {
    "robot": "panda",
    "task_space": "pose",
    "path": {
        "type": "line",
        "start": {"position": [0.4522, -0.3264, 0.5868], "orientation": {"quaternion": [0.8266, 0.2134, 0.2397, -0.4623]}},
        "goal": {"position": [0.2401, -0.242, 0.4128], "orientation": {"quaternion": [0.9443, 0.182, -0.0636, -0.2668]}},
    },
    "timing": {"duration": 2},
    "initial_configuration": [-1.6888, 0.2717, 1.0188, -1.5474, 0.7852, 1.2487, -1.0482],
}
"""A Panda line on which joint 1 used to reach its bound at t = 1.72 s, then jump 0.585 rad (0.36 at 401 samples), unreported."""


def _limit_margins(robot, q):
    lower, upper = robot.position_limits[:, 0], robot.position_limits[:, 1]
    return np.minimum(q - lower, upper - q).min(axis=0)


@pytest.mark.parametrize("samples", [101, 401])
def test_a_redundant_arm_follows_a_line_inside_its_limits_without_a_jump(samples):
    plan = task_plan({**PANDA_LINE_NEAR_A_LIMIT, "samples": samples})
    robot = catalogue_robot("panda")
    q, velocity, times = plan.joints.position, plan.joints.velocity, plan.times
    assert plan.ik.branch_switches == [] and plan.ik_notes == []
    assert _limit_margins(robot, q).min() > 0.55 and _limit_margins(robot, q)[1] > 1.2  # was 2e-8: joint 1 on its bound
    assert plan.limits_check["satisfied"] is True  # was 21 violations, velocities 17.8x the limit
    assert (np.abs(velocity) / robot.velocity_limits).max() < 0.5
    # every returned step is what the velocities at its ends explain (trapezoid rule within 2x), no jump
    steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
    speeds = np.linalg.norm(velocity, axis=1)
    assert np.all(steps <= 2 * np.maximum(speeds[1:], speeds[:-1]) * np.diff(times) + 1e-6)
    assert plan.task_error()["position"] <= 1e-9 and plan.task_error()["orientation"] <= 1e-9


def test_a_redundant_arm_joint_spline_knots_come_from_a_path_inside_its_limits():
    plan = task_plan({**PANDA_LINE_NEAR_A_LIMIT, "mapping": "joint_spline", "samples": 101})
    robot = catalogue_robot("panda")
    assert plan.ik.branch_switches == [] and plan.ik_notes == []
    assert _limit_margins(robot, plan.ik.q).min() > 0.55  # the IK path the knots are taken from (was on joint 1's bound)
    assert np.abs(np.diff(plan.ik.q, axis=0)).max() < 0.02  # 201 instants of a 2 s line: no jump (was 0.36 rad)
    np.testing.assert_allclose(plan.joint_plan.trajectory(np.array([2.0]), 0)[0], plan.ik.q[-1], atol=1e-12)
    assert plan.limits_check["satisfied"] is True


def test_a_jump_the_task_motion_does_not_explain_is_reported_with_its_instant():
    # the RP robot with q2 >= 0 through its base, with branch_jump 10 rad: only the velocity test sees q1 turn by pi
    body = {**RP_THROUGH_ITS_BASE, "ik": {"branch_jump": 10}}
    plan = task_plan(body)
    (switch,) = plan.ik.branch_switches
    assert switch.joint == 0 and switch.jump == pytest.approx(math.pi, abs=1e-6) and switch.reason == "not explained by the task motion"
    assert 1.4 < switch.time < 1.6 and switch.step > 10 * switch.explained
    assert plan.ik_times[switch.index - 1] <= 1.5 <= plan.ik_times[switch.index]  # the tip crosses the base at t = 1.5 s
    answer = plan.response()["ik"]
    assert answer["branch_switches"][0]["reason"] == "not explained by the task motion" and "jumps 1 time(s)" in answer["notes"][0]


FIVE_JOINT_ARM = {
    "dh": {
        "joints": [
            {"type": "revolute", "d": 0.3, "alpha": math.pi / 2, "position": [-3, 3]},
            {"type": "revolute", "a": 0.4, "position": [-3, 3]},
            {"type": "revolute", "a": 0.35, "position": [-3, 3]},
            {"type": "revolute", "alpha": math.pi / 2, "position": [-3, 3]},
            {"type": "revolute", "d": 0.1, "position": [-3, 3]},
        ]
    }
}

_POSE = {"orientation": {"quaternion": [1, 0, 0, 0]}}
FIVE_JOINT_POSE_LINE = {
    "robot": FIVE_JOINT_ARM,
    "task_space": "pose",
    "path": {"type": "line", "start": {"position": [0.5, 0.0, 0.4], **_POSE}, "goal": {"position": [0.5, 0.2, 0.4], **_POSE}},
    "timing": {"duration": 2},
}
"""A 6-D pose line asked of the 5-joint arm."""


def test_an_arm_with_fewer_joints_than_the_task_gets_a_422_saying_so():
    """A 5-joint arm cannot follow a 6-D pose path; the answer says so and suggests position."""
    body = dict(FIVE_JOINT_POSE_LINE)
    for extra in ({}, {"initial_configuration": [0.1, 0.2, 0.3, 0.4, 0.5]}):
        with pytest.raises(InvalidProblem) as raised:
            task_plan({**body, **extra})
        assert raised.value.errors[0]["loc"] == ("task_space",)
        assert "5 joints cannot follow a 6-D pose" in raised.value.message and "use task_space 'position'" in raised.value.message
    robot = planner.robots.robot_from_spec(FIVE_JOINT_ARM)  # and the suggestion works: position paths of the arm's own tip
    q0 = np.array([0.2, 0.6, -0.9, 0.4, 0.0])
    start = robot.forward(q0)[:3, 3]
    moved = task_plan(
        {
            **body,
            "task_space": "position",
            "path": {"type": "line", "start": start.tolist(), "goal": (start + [0, 0.05, 0]).tolist()},
            "initial_configuration": q0.tolist(),
        }
    )
    assert moved.task_error()["position"] <= 1e-9


def test_planar_on_a_two_joint_planar_robot_suggests_planar_position_which_plans():
    from tests.planner.robots.test_catalogue import TWO_LINK_URDF

    robot_spec = {"urdf": TWO_LINK_URDF, "tip": "hand"}
    body = {
        "robot": robot_spec,
        "task_space": "planar",
        "path": {"type": "line", "start": [0.5, 0.2, 0.3], "goal": [0.4, 0.3, 0.5]},
        "timing": {"duration": 2},
    }
    with pytest.raises(InvalidProblem) as raised:
        task_plan(body)
    assert raised.value.errors[0]["loc"] == ("task_space",)
    assert "2 joints cannot follow (x, y, phi)" in raised.value.message and "'planar_position'" in raised.value.message
    plan = task_plan({**body, "task_space": "planar_position", "path": {"type": "line", "start": [0.5, 0.2], "goal": {"position": [0.4, 0.3]}}})
    robot = planner.robots.robot_from_spec(robot_spec)
    for k in (0, plan.times.size // 2, plan.times.size - 1):  # the tip at the line's point, by forward kinematics
        s = 10 * (plan.times[k] / 2) ** 3 - 15 * (plan.times[k] / 2) ** 4 + 6 * (plan.times[k] / 2) ** 5
        np.testing.assert_allclose(robot.forward(plan.joints.position[k])[:2, 3], [0.5 - 0.1 * s, 0.2 + 0.1 * s], atol=1e-9)
    answer = plan.response()
    assert answer["task_space"] == "planar_position" and plan.task == "planar_position"
    with pytest.raises(InvalidProblem, match="z = 0"):  # a z off the robot's plane is refused, as for position
        task_plan({**body, "task_space": "planar_position", "path": {"type": "line", "start": [0.5, 0.2, 0.1], "goal": [0.4, 0.3]}})
    with pytest.raises(InvalidProblem) as raised:
        task_plan({**body, "robot": "panda", "task_space": "planar_position", "path": {"type": "line", "start": [0.5, 0.2], "goal": [0.4, 0.3]}})
    assert raised.value.errors[0]["loc"] == ("task_space",) and "use 'position'" in raised.value.message


def test_a_path_in_millimetres_is_told_how_far_out_of_reach_it_is():
    body = {
        "robot": "ur5e",
        "task_space": "position",
        "path": {"type": "line", "start": [500, 100, 300], "goal": [400, 200, 300]},
        "timing": {"duration": 2},
    }
    with pytest.raises(Unreachable) as raised:
        task_plan(body)
    error = raised.value.errors[0]
    # the arm stretched towards the target: the gap is the target's distance (591.6 m) less the reach (about 1 m)
    assert 591.6 - 1.5 < error["residual"] < 591.6
    assert f"{error['residual']:.3g} m away from anything the tip reaches" in error["msg"] and "millimetres" in error["msg"]
    near = {**body, "path": {"type": "line", "start": [0.5, 0.1, 0.3], "goal": [1.5, 0.1, 0.3]}}
    with pytest.raises(Unreachable) as raised:  # just out of reach: no units hint
        task_plan(near)
    assert "m from the target's position" in raised.value.message and "millimetres" not in raised.value.message
