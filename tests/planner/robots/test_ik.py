"""Inverse kinematics: round trips IK(FK(q)) on the branch of a nearby warm start, closed-form branches against the
numeric iteration, paths warm-started sample to sample, branch switches reported, unreachable targets typed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.errors import InvalidProblem, Unreachable
from planner.robots import catalogue_robot, inverse_kinematics, inverse_kinematics_along, task_error
from planner.robots.closed_form import CLOSED_FORMS

TASK = {
    "rpr-planar": "planar",
    "3r-planar": "planar",
    "pr-planar": "planar_position",
    "rp-planar": "planar_position",
    "panda": "pose",
    "ur5e": "pose",
}
SIGMA_MIN = 0.05
"""Configurations whose task Jacobian has a smaller singular value are left out (near a singularity IK's branch is ill-defined)."""


def wrapped_difference(robot, q, reference):
    """q - reference with revolute joints wrapped into (-pi, pi]."""
    difference = np.asarray(q) - np.asarray(reference)
    return np.where(robot._revolute, np.angle(np.exp(1j * difference)), difference)


def regular_configurations(robot, task, count, seed=0, margin=0.1):
    """Random configurations inside the limits (by ``margin``), away from singularities."""
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        q = robot._random_configuration(rng)
        lower = np.where(np.isfinite(robot._lower), robot._lower + margin, -np.inf)
        upper = np.where(np.isfinite(robot._upper), robot._upper - margin, np.inf)
        if np.all(q > lower) and np.all(q < upper) and robot.singular_values(q, task)[-1] > SIGMA_MIN:
            found.append(q)
    return found


@pytest.mark.parametrize("name", list(TASK))
def test_round_trip_recovers_q_on_the_same_branch(name):
    robot, task = catalogue_robot(name), TASK[name]
    rng = np.random.default_rng(11)
    redundant = robot.dof > len(robot.task_jacobian(np.zeros(robot.dof), task))
    for q in regular_configurations(robot, task, 25):
        target = robot.forward(q) if task == "pose" else robot.task_value(q, task)
        start = np.clip(q + rng.uniform(-0.05, 0.05, robot.dof), robot._lower, robot._upper)
        for closed_form in (False, True):
            result = inverse_kinematics(robot, target, task, start, closed_form=closed_form)
            assert result.converged and result.residual <= 1e-10
            position_error, orientation_error = task_error(robot, result.q, target, task)
            assert position_error <= 1e-9 and orientation_error <= 1e-9
            achieved = robot.forward(result.q)  # and by forward kinematics directly, not the solver's error measure
            if task == "pose":
                assert np.linalg.norm(achieved[:3, 3] - target[:3, 3]) <= 1e-9 and _rotation_angle(achieved[:3, :3].T @ target[:3, :3]) <= 1e-9
            else:
                assert np.linalg.norm(achieved[:2, 3] - target[:2]) <= 1e-9
                if task == "planar":
                    assert abs(np.angle(np.exp(1j * (math.atan2(achieved[1, 0], achieved[0, 0]) - target[2])))) <= 1e-9
            assert robot.within_limits(result.q)
            if redundant:  # a 7R arm for a 6-d pose: a nearby point of the self-motion manifold, not q itself
                assert np.abs(wrapped_difference(robot, result.q, q)).max() < 0.2
            else:
                assert np.abs(wrapped_difference(robot, result.q, q)).max() < 1e-8


@pytest.mark.parametrize("name", list(CLOSED_FORMS))
def test_closed_form_branches_reach_the_target_and_one_is_the_numeric_solution(name):
    robot, task = catalogue_robot(name), TASK[name]
    rng = np.random.default_rng(5)
    for q in regular_configurations(robot, task, 20, seed=3):
        target = robot.task_value(q, task)
        branches = CLOSED_FORMS[name](robot, target, task)
        assert len(branches) == 2
        for branch in branches:  # every branch reaches the target by Pinocchio's forward kinematics
            assert np.abs(robot.task_value(branch, task, previous=target) - target).max() < 1e-12
        numeric = inverse_kinematics(robot, target, task, q + rng.uniform(-0.05, 0.05, robot.dof), closed_form=False, respect_limits=False)
        assert numeric.converged
        distances = [np.abs(wrapped_difference(robot, branch, numeric.q)).max() for branch in branches]
        assert min(distances) < 1e-8
        assert max(distances) > 1e-3  # the other branch is a different configuration


def test_a_warm_start_near_the_other_branch_gives_the_other_branch():
    """3R elbow up / elbow down: the initial configuration picks the branch, numeric or closed-form seeded."""
    robot = catalogue_robot("3r-planar")
    q = np.array([0.3, 1.1, -0.4])
    target = robot.task_value(q, "planar")
    other = next(b for b in CLOSED_FORMS["3r-planar"](robot, target, "planar") if abs(b[1] - q[1]) > 1e-3)
    for closed_form in (False, True):
        result = inverse_kinematics(robot, target, "planar", other + 0.05, closed_form=closed_form)
        assert result.converged and np.abs(wrapped_difference(robot, result.q, other)).max() < 1e-9
        assert result.q[1] < 0  # elbow down


def test_position_limits_are_honoured():
    """rpr-planar's q2 >= 0: from a start on the q2 < 0 side, IK still returns the q2 >= 0 solution."""
    robot = catalogue_robot("rpr-planar")
    q = np.array([0.4, 1.5, 0.2])
    target = robot.task_value(q, "planar")
    q_mirror = np.array([q[0] + math.pi, -q[1], q[2] - math.pi])
    assert np.abs(robot.task_value(q_mirror, "planar", previous=target) - target).max() < 1e-12
    seeded = inverse_kinematics(robot, target, "planar", q_mirror)  # the closed form's q2 >= 0 branch seeds the iteration
    assert seeded.converged and seeded.q[1] >= 0 and np.abs(wrapped_difference(robot, seeded.q, q)).max() < 1e-8
    # numerically alone, the projected iteration stops at q2 = 0 (a stationary point: with q2 = 0, q1 does not move the
    # wrist); it says so (not converged, q within the limits), and random restarts find the solution
    stuck = inverse_kinematics(robot, target, "planar", q_mirror, closed_form=False)
    assert not stuck.converged and stuck.q[1] == 0.0 and stuck.residual > 0.1
    restarted = inverse_kinematics(robot, target, "planar", q_mirror, closed_form=False, restarts=10)
    assert restarted.converged and restarted.q[1] >= 0 and np.abs(wrapped_difference(robot, restarted.q, q)).max() < 1e-8
    free = inverse_kinematics(robot, target, "planar", q_mirror + 0.01, closed_form=False, respect_limits=False)
    assert free.converged and free.q[1] < 0  # without the limit the mirror branch is the nearest


def panda_line(count=200, length=0.4):
    robot = catalogue_robot("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785])
    start = robot.forward(q0)
    targets = np.repeat(start[None], count, axis=0)
    targets[:, :3, 3] = start[:3, 3] + np.outer(np.linspace(0, 1, count), [0.0, length, 0.0])
    return robot, q0, targets


def test_panda_line_is_followed_pointwise_with_task_error_below_1e_9():
    robot, q0, targets = panda_line()
    times = np.linspace(0, 2, len(targets))
    path = inverse_kinematics_along(robot, targets, "pose", q0, times=times)
    assert path.q.shape == (len(targets), 7) and not path.branch_switches
    for q, target in zip(path.q, targets):  # by forward kinematics, independently of the solver's own residuals
        achieved = robot.forward(q)
        assert np.linalg.norm(achieved[:3, 3] - target[:3, 3]) <= 1e-9
        assert _rotation_angle(achieved[:3, :3].T @ target[:3, :3]) <= 1e-9
        assert robot.within_limits(q)
    assert path.task_errors.max() <= 1e-9
    assert np.abs(np.diff(path.q, axis=0)).max() < 0.05  # continuous: samples 2 mm apart move the joints little


def _rotation_angle(rotation):
    """The angle of a rotation matrix, accurate near 0: atan2(|axis part|, cos part)."""
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]]) / 2
    return math.atan2(np.linalg.norm(axis), (np.trace(rotation) - 1) / 2)


def test_a_branch_flip_is_reported_not_hidden():
    """3R: the elbow straightens along a path (q2: 2 -> 0.001, elbow up), then the next target is only 0.3 rad of
    elbow away on the elbow-down side: the solution flips the elbow's sign, and the jump is a reported switch."""
    robot = catalogue_robot("3r-planar")
    elbow_up = [np.array([0.3, 2.0 * (1 - s) + 1e-3, -0.4]) for s in np.linspace(0, 1, 21)]
    targets = [robot.task_value(q, "planar") for q in elbow_up]
    smooth = inverse_kinematics_along(robot, targets, "planar", elbow_up[0], 0.3, closed_form=False)
    assert not smooth.branch_switches and smooth.q[:, 1].min() > 0  # the warm start keeps the elbow up: no false alarm
    targets.append(robot.task_value(np.array([0.3, -0.3, -0.4]), "planar"))
    times = np.linspace(0, 2.2, len(targets))
    result = inverse_kinematics_along(robot, targets, "planar", elbow_up[0], 0.3, times=times, closed_form=False)
    assert result.task_errors.max() <= 1e-9
    assert result.q[-2, 1] > 0 > result.q[-1, 1]  # the elbow flipped
    assert len(result.branch_switches) == 1
    switch = result.branch_switches[0]
    assert switch.index == len(targets) - 1 and switch.time == pytest.approx(2.2) and switch.joint in (0, 1, 2)
    assert switch.jump == pytest.approx(np.abs(result.q[-1] - result.q[-2]).max()) and switch.jump > 0.3
    assert switch.as_dict()["before"] == result.q[-2].tolist() and switch.as_dict()["after"] == result.q[-1].tolist()


def test_unreachable_target_names_the_sample_time_target_and_residual():
    robot = catalogue_robot("3r-planar")  # reach 1.25 m
    targets = [[1.0, 0.0, 0.0], [1.1, 0.0, 0.0], [1.5, 0.0, 0.0]]
    with pytest.raises(Unreachable) as caught:
        inverse_kinematics_along(robot, targets, "planar", [0.0, 0.5, -0.5], times=[0.0, 0.5, 1.0])
    entry = caught.value.errors[0]
    assert entry["index"] == 2 and entry["time"] == 1.0 and entry["target"] == [1.5, 0.0, 0.0]
    assert entry["residual"] == pytest.approx(0.25, abs=1e-6)  # the closest the tip gets: fully stretched, 0.25 m short
    assert "t = 1 s" in caught.value.message and "residual 0.25" in caught.value.message
    assert isinstance(caught.value, Unreachable) and entry["type"] == "unreachable"
    single = inverse_kinematics(robot, [1.5, 0.0, 0.0], "planar", [0.0, 0.5, -0.5])
    assert not single.converged and single.residual == pytest.approx(0.25, abs=1e-6)


def test_ik_input_errors_are_typed():
    robot = catalogue_robot("panda")
    with pytest.raises(InvalidProblem, match="has 7 joints"):
        inverse_kinematics(robot, np.eye(4), "pose", [0.0] * 6)
    with pytest.raises(InvalidProblem, match="not a task"):
        inverse_kinematics(robot, np.eye(4), "orientation", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="moves in its base xy plane"):
        inverse_kinematics(robot, [0, 0, 0], "planar", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="rotation matrix"):
        inverse_kinematics(robot, np.diag([2.0, 1.0, 1.0, 1.0]), "pose", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="unit norm"):
        inverse_kinematics(robot, [0.3, 0, 0.5, 0, 0, 0, 2.0], "pose", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="non-finite"):
        inverse_kinematics(robot, [0.3, 0, math.nan, 0, 0, 0, 1.0], "pose", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="empty"):
        inverse_kinematics_along(robot, [], "pose", [0.0] * 7)
    with pytest.raises(InvalidProblem, match="times has shape"):
        inverse_kinematics_along(robot, [np.eye(4)], "pose", [0.0] * 7, times=[0.0, 1.0])
    with pytest.raises(InvalidProblem, match="branch_jump_threshold"):
        inverse_kinematics_along(robot, [np.eye(4)], "pose", [0.0] * 7, -1.0)


def test_the_sample_and_urdf_caps_are_enforced(monkeypatch):
    from planner.robots import robot_from_spec, schema, targets

    robot = catalogue_robot("3r-planar")
    monkeypatch.setattr(targets, "MAX_IK_SAMPLES", 3)
    with pytest.raises(InvalidProblem, match=r"targets has 4 entries, above the cap 3 \(PLANNER_MAX_TASK_SAMPLES\)"):
        inverse_kinematics_along(robot, [[1.0, 0.0, 0.0]] * 4, "planar", [0.0, 0.5, -0.5])
    with pytest.raises(InvalidProblem) as caught:
        robot_from_spec({"urdf": "<robot>" + " " * schema.MAX_URDF_CHARS + "</robot>", "tip": "a"})
    assert caught.value.errors[0]["loc"] == ("robot", "urdf") and f"at most {schema.MAX_URDF_CHARS} characters" in caught.value.message


def test_a_jump_below_the_absolute_threshold_is_still_reported_against_the_task_motion():
    """rpr-planar (q2 >= 0) with its wrist point crossing the base between two samples: q1 and q3 must turn by pi there.
    With branch_jump_threshold 10 rad only the velocity test can see it: the step (4.44 rad) against the step the task
    motion explains (J^+ dr, 0.07 rad at both ends)."""
    robot = catalogue_robot("rpr-planar")
    s = np.linspace(0, 1, 20)  # the wrist from (-0.5, -0.5) to (0.5, 0.5), through the origin between samples 9 and 10
    targets = [[1.0 - 0.5 + v, -0.5 + v, 0.0] for v in s]
    times = np.linspace(0, 1.9, 20)
    start = [-math.pi / 4, math.sqrt(0.5), math.pi / 4]
    path = inverse_kinematics_along(robot, targets, "planar", start, 10.0, times=times)
    assert path.task_errors.max() <= 1e-9 and path.q[:, 1].min() >= 0
    assert len(path.branch_switches) == 1
    switch = path.branch_switches[0]
    assert switch.index == 10 and switch.time == pytest.approx(1.0) and switch.joint in (0, 2)
    assert switch.jump == pytest.approx(math.pi, abs=1e-9) and switch.reason == "not explained by the task motion"
    assert switch.step == pytest.approx(np.linalg.norm(path.q[10] - path.q[9])) and switch.step > 10 * switch.explained
    assert max(np.linalg.norm(path.q[i] - path.q[i - 1]) for i in range(1, 20) if i != 10) < 0.2  # the other steps are smooth


def test_a_redundant_arm_keeps_away_from_its_limits_in_the_null_space():
    """Panda (7 joints for a 6-d pose), the task tests' line near a limit: the self-motion is the gradient projection of Siciliano's
    joint-range criterion, so joint 1 (at its bound at t = 1.72 s before, then a 0.585 rad jump) stays 1.3 rad inside;
    with the gain 0 the path is the pseudo-inverse one. Both continuous: no step above twice the task-induced one."""
    from scipy.spatial.transform import Rotation, Slerp

    robot = catalogue_robot("panda")
    count = 201
    tau = np.linspace(0, 1, count)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    start, goal = np.array([0.4522, -0.3264, 0.5868]), np.array([0.2401, -0.242, 0.4128])
    rotations = Slerp([0, 1], Rotation.from_quat([[0.8266, 0.2134, 0.2397, -0.4623], [0.9443, 0.182, -0.0636, -0.2668]]))(s)
    targets = np.repeat(np.eye(4)[None], count, axis=0)
    targets[:, :3, :3], targets[:, :3, 3] = rotations.as_matrix(), start + np.outer(s, goal - start)
    q0 = [-1.6888, 0.2717, 1.0188, -1.5474, 0.7852, 1.2487, -1.0482]
    lower, upper = robot.position_limits[:, 0], robot.position_limits[:, 1]
    margins = {}
    for gain in (None, 0.0):
        path = inverse_kinematics_along(robot, targets, "pose", q0, times=2 * tau, joint_limit_gain=gain)
        assert path.task_errors.max() <= 1e-9 and not path.branch_switches
        assert np.abs(np.diff(path.q, axis=0)).max() < 0.01  # 201 samples of a 2 s line: no jump
        margins[gain] = np.minimum(path.q - lower, upper - path.q).min(axis=0)
    assert margins[None][1] > 1.2 and margins[None].min() > 0.55
    assert margins[None][1] > margins[0.0][1] + 0.1  # the push: joint 1 further from its bound than the pseudo-inverse path keeps it
