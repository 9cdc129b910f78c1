"""The seeds' robots: seed 002 Ex. 3 (d, e), the RPR robot at the half-time of its Cartesian task, and seed 004 Ex. 4,
the PR robot's via point and singular start and goal. Targets are derived from the exercises' constraints; the
seeds' printed (rounded) figures are only compared with, at their printed precision."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.robots import catalogue_robot, inverse_kinematics, inverse_kinematics_along, task_error
from planner.robots.closed_form import CLOSED_FORMS

# seed 002 Ex. 3: A, B [m], alpha_A, alpha_B (to the surface normal), V [m/s], Omega [rad/s], T [s], L = 1 m
A, B = np.array([5.2, 1.5]), np.array([2.2, -2.5])
ALPHA_A, ALPHA_B = math.radians(-60.0), math.radians(30.0)
SPEED, ANGULAR_SPEED, DURATION = 2.5, math.radians(45.0), 2.0
PRINTED = 6e-5
"""The seeds print 4 decimals (and round -2.15625 to -2.1562): half a unit of the last digit, and a little more."""


def _monomial_row(t: float, derivative: int) -> list[float]:
    return [math.factorial(k) / math.factorial(k - derivative) * t ** (k - derivative) if k >= derivative else 0.0 for k in range(6)]


def seed_002_timing_law():
    """The quintic s(t) of Ex. 3 (b): s(0) = 0, s'(0) = V / |B - A| (= Omega / (alpha_B - alpha_A)), s''(0) = 0,
    s(T) = 1, s'(T) = s''(T) = 0, as monomial coefficients in t (solved here, not typed from eq. (10))."""
    initial_speed = SPEED / np.linalg.norm(B - A)
    assert initial_speed == pytest.approx(ANGULAR_SPEED / (ALPHA_B - ALPHA_A))  # eq. (6): the two conditions agree
    rows = [
        _monomial_row(0, 0),
        _monomial_row(0, 1),
        _monomial_row(0, 2),
        _monomial_row(DURATION, 0),
        _monomial_row(DURATION, 1),
        _monomial_row(DURATION, 2),
    ]
    return np.linalg.solve(rows, [0.0, initial_speed, 0.0, 1.0, 0.0, 0.0])


def seed_002_task(t: float):
    """(x, y, phi) and its rate at t: p = A + (B - A) s, alpha = alpha_A + (alpha_B - alpha_A) s, and the robot's absolute
    orientation phi = alpha + atan2(A_y - B_y, A_x - B_x) + 90 deg - 180 deg (eq. 15)."""
    coefficients = seed_002_timing_law()
    s, speed = float(np.dot(_monomial_row(t, 0), coefficients)), float(np.dot(_monomial_row(t, 1), coefficients))
    tau = t / DURATION
    assert s == pytest.approx(3 * tau**5 - 7 * tau**4 + 4 * tau**3 + tau, abs=1e-14)  # eq. (10)
    offset = math.atan2(A[1] - B[1], A[0] - B[0]) + math.pi / 2 - math.pi
    assert math.degrees(offset) == pytest.approx(-36.87, abs=0.005)
    p = A + (B - A) * s
    target = np.array([p[0], p[1], ALPHA_A + (ALPHA_B - ALPHA_A) * s + offset])
    rate = np.array([*(B - A) * speed, (ALPHA_B - ALPHA_A) * speed])
    return target, rate, s


def test_seed_002_half_time_configuration_jacobian_and_joint_velocity():
    robot = catalogue_robot("rpr-planar")
    target, rate, s = seed_002_task(1.0)
    assert s == pytest.approx(0.6562, abs=PRINTED)
    assert target == pytest.approx([3.2313, -1.1250, -0.6599], abs=PRINTED)
    result = inverse_kinematics(robot, target, "planar", [0.0, 1.0, 0.0])
    assert result.converged
    assert task_error(robot, result.q, target, "planar")[0] <= 1e-9 and task_error(robot, result.q, target, "planar")[1] <= 1e-9
    assert result.q == pytest.approx([1.3641, 2.4943, -2.0239], abs=PRINTED)
    assert np.degrees(result.q[[0, 2]]) == pytest.approx([78.15, -115.96], abs=0.005)
    jacobian = robot.task_jacobian(result.q, "planar")
    assert jacobian == pytest.approx(np.array([[1.1250, 0.9787, 0.6130], [3.2313, -0.2053, 0.7901], [1, 0, 1]]), abs=PRINTED)
    assert rate == pytest.approx([-2.1562, -2.8750, 1.1290], abs=PRINTED)
    assert math.degrees(rate[2]) == pytest.approx(64.69, abs=0.005)
    joint_velocity = np.linalg.solve(jacobian, rate)
    assert joint_velocity == pytest.approx([-1.7125, -2.0145, 2.8415], abs=PRINTED)
    assert math.degrees(joint_velocity[0]) == pytest.approx(-98.12, abs=0.005) and math.degrees(joint_velocity[2]) == pytest.approx(162.81, abs=0.005)
    # the Jacobian maps the rate back: the tip's (vx, vy, wz) for q' is the task rate
    assert jacobian @ joint_velocity == pytest.approx(rate, abs=1e-12)


def test_seed_002_solution_is_unique_with_q2_non_negative():
    """Every start (numeric iteration, closed form or random restarts) reaches the same configuration; only one
    closed-form branch is within q2 >= 0."""
    robot = catalogue_robot("rpr-planar")
    target, _, _ = seed_002_task(1.0)
    branches = CLOSED_FORMS["rpr-planar"](robot, target, "planar")
    assert len(branches) == 2 and sum(branch[1] >= 0 for branch in branches) == 1
    reference = inverse_kinematics(robot, target, "planar", [0.0, 1.0, 0.0]).q
    rng = np.random.default_rng(4)
    for _ in range(10):
        start = rng.uniform([-math.pi, 0.0, -math.pi], [math.pi, 4.0, math.pi])
        result = inverse_kinematics(robot, target, "planar", start, closed_form=False, restarts=20)
        assert result.converged and result.q[1] >= 0
        wrapped = np.angle(np.exp(1j * (result.q - reference)))
        assert abs(wrapped[0]) < 1e-9 and abs(result.q[1] - reference[1]) < 1e-9 and abs(wrapped[2]) < 1e-9


def test_seed_002_task_along_the_whole_path_keeps_one_configuration_branch():
    """q(s) from eq. (18) is unique and continuous: a pointwise IK of the whole task, warm-started, never jumps."""
    robot = catalogue_robot("rpr-planar")
    times = np.linspace(0.0, DURATION, 201)
    targets = np.array([seed_002_task(t)[0] for t in times])
    path = inverse_kinematics_along(robot, targets, "planar", [0.0, 1.0, 0.0], 0.5, times=times)
    assert not path.branch_switches and path.q[:, 1].min() > 0 and path.task_errors.max() <= 1e-9
    for q, target in zip(path.q, targets):  # eq. (18), the seed's closed form, written out here
        wx, wy = target[0] - math.cos(target[2]), target[1] - math.sin(target[2])
        q1 = math.atan2(wx, -wy)
        expected = np.array([q1, math.hypot(wx, wy), target[2] - q1])
        assert np.abs(np.angle(np.exp(1j * (q[[0, 2]] - expected[[0, 2]])))).max() < 1e-9 and abs(q[1] - expected[1]) < 1e-9


# seed 004 Ex. 4: the numeric example L = 1, S = 0, Delta = 3 [m] (eq. 10)
LENGTH, START_X, DISPLACEMENT = 1.0, 0.0, 3.0


def test_seed_004_via_point_on_the_minus_branch():
    robot = catalogue_robot("pr-planar")
    assert robot.dh.dh.joints[1].a == LENGTH
    via = np.array([START_X + DISPLACEMENT / 2, LENGTH / 4])
    expected = np.array([START_X + DISPLACEMENT / 2 - LENGTH * math.sqrt(15) / 4, math.atan2(1, math.sqrt(15))])
    start_configuration = np.array([START_X, math.pi / 2])
    for closed_form in (True, False):
        result = inverse_kinematics(robot, via, "planar_position", start_configuration, closed_form=closed_form)
        assert result.converged and np.abs(result.q - expected).max() < 1e-9
    minus, plus = CLOSED_FORMS["pr-planar"](robot, via, "planar_position")
    assert np.abs(minus - expected).max() < 1e-12
    assert plus[0] > via[0] > minus[0]  # '+': the base of the second link right of P_mid; '-': left of it
    assert plus == pytest.approx([START_X + DISPLACEMENT / 2 + LENGTH * math.sqrt(15) / 4, math.pi - math.atan2(1, math.sqrt(15))], abs=1e-12)


@pytest.mark.parametrize("x", [START_X, START_X + DISPLACEMENT])
def test_seed_004_start_and_goal_are_singular(x):
    """P_start = (S, L), P_goal = (S + Delta, L) -> q = (x, pi/2), where rank J = 1."""
    robot = catalogue_robot("pr-planar")
    result = inverse_kinematics(robot, [x, LENGTH], "planar_position", [x + 0.1, 1.4])
    assert result.converged and result.q == pytest.approx([x, math.pi / 2], abs=1e-6)
    singular_values = robot.singular_values([x, math.pi / 2], "planar_position")
    assert singular_values[0] == pytest.approx(math.sqrt(1 + LENGTH**2), abs=1e-12)  # J = [[1, -L sin q2], [0, L cos q2]] = [[1, -1], [0, 0]]
    assert singular_values[1] < 1e-15
    assert np.linalg.matrix_rank(robot.task_jacobian([x, math.pi / 2], "planar_position")) == 1
    # at P_mid: sigma^2 = 1 +- sqrt(1 - det^2) with det = L cos q2 = sqrt(15)/4 (L = 1): sigma_min = sqrt(3)/2, regular
    via = inverse_kinematics(robot, [START_X + DISPLACEMENT / 2, LENGTH / 4], "planar_position", [START_X, math.pi / 2]).q
    assert robot.singular_values(via, "planar_position") == pytest.approx([math.sqrt(1.25), math.sqrt(0.75)], abs=1e-12)
