"""The double_s family: against Ruckig on random 7-joint cases (time and phase synchronization), one joint's
motion against Ruckig's samples, degenerate joints, the binding phases, a given duration and the bad bodies."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planner
from planner.errors import InvalidProblem

ruckig = pytest.importorskip("ruckig")


def ruckig_trajectory(start, goal, velocity, acceleration, jerk, synchronization="time", start_velocity=None, end_velocity=None):
    dof = len(start)
    parameters = ruckig.InputParameter(dof)
    parameters.current_position, parameters.target_position = list(map(float, start)), list(map(float, goal))
    if start_velocity is not None:
        parameters.current_velocity = list(map(float, start_velocity))
    if end_velocity is not None:
        parameters.target_velocity = list(map(float, end_velocity))
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = (list(map(float, x)) for x in (velocity, acceleration, jerk))
    parameters.synchronization = {"time": ruckig.Synchronization.Time, "phase": ruckig.Synchronization.Phase}[synchronization]
    trajectory = ruckig.Trajectory(dof)
    assert ruckig.Ruckig(dof).calculate(parameters, trajectory) in (ruckig.Result.Working, ruckig.Result.Finished)
    return trajectory


def ruckig_states(trajectory, times) -> tuple[np.ndarray, np.ndarray]:
    states = [trajectory.at_time(float(t)) for t in times]
    return np.array([s[0] for s in states]), np.array([s[1] for s in states])


def random_limits(rng, dof=7):
    return rng.uniform(0.5, 3, dof), rng.uniform(1, 10, dof), rng.uniform(5, 100, dof)


def test_seven_joints_time_synchronized_take_ruckigs_synchronized_duration():
    rng = np.random.default_rng(16)
    for _ in range(25):
        q0, q1 = rng.uniform(-2, 2, (2, 7))
        V, A, J = random_limits(rng)
        plan = planner.double_s([q0, q1], limits={"velocity": V, "acceleration": A, "jerk": J})
        reference = ruckig_trajectory(q0, q1, V, A, J)
        assert plan.duration == pytest.approx(reference.duration, rel=1e-9)
        assert plan.limits_check.satisfied
        np.testing.assert_allclose(plan.trajectory(plan.duration), q1, rtol=0, atol=1e-12)
        ends = plan.trajectory.knot_states(3)[:, -1]
        np.testing.assert_allclose(ends[1:], 0, atol=1e-12)


def test_phase_synchronization_matches_ruckig_phase_and_stays_on_the_line():
    rng = np.random.default_rng(2)
    for _ in range(25):
        q0, q1 = rng.uniform(-2, 2, (2, 7))
        V, A, J = (np.full(7, x) for x in (rng.uniform(0.5, 3), rng.uniform(1, 10), rng.uniform(5, 100)))
        plan = planner.double_s([q0, q1], limits={"velocity": V, "acceleration": A, "jerk": J}, synchronization="phase")
        reference = ruckig_trajectory(q0, q1, V, A, J, synchronization="phase")
        assert plan.duration == pytest.approx(reference.duration, rel=1e-9)
        times = np.linspace(0, plan.duration, 301)
        position, velocity = ruckig_states(reference, np.minimum(times, reference.duration))
        np.testing.assert_allclose(plan.trajectory(times), position, rtol=0, atol=1e-8)
        np.testing.assert_allclose(plan.trajectory(times, 1), velocity, rtol=0, atol=1e-8)
        dq = q1 - q0
        q = plan.trajectory(times)
        off = q - q0 - ((q - q0) @ dq / (dq @ dq))[:, None] * dq
        assert np.abs(off).max() <= 1e-12 * max(1.0, np.abs(q).max())


def test_one_joint_positions_and_velocities_match_ruckig_including_degenerate_cases():
    cases = [
        (0.0, 1.0, 1.0, 2.0, 10.0),  # every phase
        (0.0, 0.05, 1.0, 2.0, 10.0),  # no constant acceleration, no cruise
        (0.0, 1.0, 1.0, 10.0, 10.0),  # A never reached: no constant-acceleration phase
        (-1.0, 3.0, 0.3, 5.0, 200.0),  # a long cruise
    ]
    for q0, q1, V, A, J in cases:
        plan = planner.double_s([q0, q1], limits={"velocity": V, "acceleration": A, "jerk": J})
        reference = ruckig_trajectory([q0], [q1], [V], [A], [J])
        assert plan.duration == pytest.approx(reference.duration, rel=1e-9)
        times = np.linspace(0, plan.duration, 501)
        position, velocity = ruckig_states(reference, np.minimum(times, reference.duration))
        np.testing.assert_allclose(plan.trajectory(times), position, rtol=0, atol=1e-8)
        np.testing.assert_allclose(plan.trajectory(times, 1), velocity, rtol=0, atol=1e-8)
        assert plan.limits_check.satisfied
        assert set(plan.trajectory.degrees.tolist()) <= {1, 2, 3}


def test_a_joint_that_does_not_move_holds_still():
    plan = planner.double_s([[0, 0.5], [1, 0.5]], limits={"velocity": 1, "acceleration": 2, "jerk": 10})
    assert plan.duration == pytest.approx(1.7, rel=1e-12)  # 1/V + V/A + A/J for joint 0
    np.testing.assert_array_equal(plan.trajectory(np.linspace(0, plan.duration, 11))[:, 1], 0.5)
    standstill = planner.double_s([0.5, 0.5], limits={"velocity": 1, "acceleration": 2, "jerk": 10})  # Ruckig's answer: 0 s
    assert standstill.duration == 0.0 and standstill.trajectory(0.0).tolist() == [0.5] and standstill.peaks["velocity"][0][0] == 0.0
    still = planner.double_s([0.5, 0.5], duration=2.0, limits={"velocity": 1, "acceleration": 2, "jerk": 10})
    assert still.duration == 2.0 and still.peaks["velocity"][0][0] == 0.0


def test_binding_phases_are_whole_phases_at_the_limits():
    plan = planner.double_s([0, 1], limits={"velocity": 1, "acceleration": 2, "jerk": 10}, synchronization="none")
    phases = plan.solver["binding_phases"]
    assert [p["quantity"] for p in phases] == ["jerk", "acceleration", "jerk", "velocity", "jerk", "acceleration", "jerk"]
    np.testing.assert_allclose([p["start_time"] for p in phases], [0, 0.2, 0.5, 0.7, 1.0, 1.2, 1.5], atol=1e-12)
    for p in phases:  # the quantity sits at its limit over the whole phase
        order = {"velocity": 1, "acceleration": 2, "jerk": 3}[p["quantity"]]
        inside = np.linspace(p["start_time"], p["end_time"], 7)[1:-1]
        limit = {"velocity": 1, "acceleration": 2, "jerk": 10}[p["quantity"]]
        np.testing.assert_allclose(np.abs(plan.trajectory(inside, order)[:, 0]), limit, rtol=1e-12)


def test_time_synchronized_with_a_given_duration_and_too_short_a_duration():
    limits = {"velocity": [1, 2], "acceleration": [2, 3], "jerk": [10, 30]}
    plan = planner.double_s([[0, 0], [1, -1]], duration=3.0, limits=limits)
    assert plan.duration == 3.0 and plan.limits_check.satisfied
    np.testing.assert_allclose(plan.trajectory(3.0), [1, -1], atol=1e-12)
    with pytest.raises(InvalidProblem) as error:
        planner.double_s([[0, 0], [1, -1]], duration=1.0, limits=limits)
    assert "duration" in error.value.message and "joint 0" in error.value.message


def test_bad_bodies_are_refused_naming_the_rule():
    with pytest.raises(InvalidProblem, match=r"limits\.jerk"):
        planner.double_s([0, 1], limits={"velocity": 1, "acceleration": 2})
    with pytest.raises(InvalidProblem, match="collinear"):
        planner.double_s([[0, 0], [1, 2]], start_velocity=[0.1, 0.1], limits={"velocity": 1, "acceleration": 2, "jerk": 10}, synchronization="phase")
    with pytest.raises(InvalidProblem, match="positions"):
        planner.double_s([1], limits={"velocity": 1, "acceleration": 2, "jerk": 10})
    with pytest.raises(InvalidProblem, match="duration is for a single move"):
        planner.double_s([0, 1, 2], duration=5.0, limits={"velocity": 1, "acceleration": 2, "jerk": 10})


def test_through_vias_each_move_is_the_point_to_point_one_at_rest_at_the_via():
    limits = {"velocity": 1, "acceleration": 2, "jerk": 10}
    plan = planner.double_s([0, 1, 1, 3], limits=limits)  # a repeated via adds nothing
    assert plan.duration == pytest.approx(1.7 + 1 / 1 * 2 + 1 / 2 + 2 / 10, rel=1e-12)  # dq/V + V/A + A/J per move
    arrivals = np.array(plan.solver["arrival_times"])
    np.testing.assert_allclose(arrivals, [0, 1.7, 1.7, plan.duration], rtol=1e-14)
    np.testing.assert_allclose(plan.trajectory(arrivals)[:, 0], [0, 1, 1, 3], atol=1e-12)
    np.testing.assert_allclose(plan.trajectory(arrivals, 1)[:, 0], 0, atol=1e-12)
    np.testing.assert_allclose(plan.trajectory(arrivals, 2)[:, 0], 0, atol=1e-9)


def test_boundary_velocities_time_synchronized_match_ruckig():
    rng = np.random.default_rng(9)
    checked = 0
    for _ in range(20):
        q0 = rng.uniform(-1, 1, 3)
        q1 = q0 + rng.uniform(1, 3, 3) * rng.choice([-1, 1], 3)
        V, A, J = random_limits(rng, 3)
        v0 = 0.2 * V * np.sign(q1 - q0)
        try:
            plan = planner.double_s([q0, q1], start_velocity=v0.tolist(), limits={"velocity": V, "acceleration": A, "jerk": J})
        except InvalidProblem as error:  # a blocked or overshooting case: said so, by name
            assert "joint" in error.message
            continue
        reference = ruckig_trajectory(q0, q1, V, A, J, start_velocity=v0)
        assert plan.duration == pytest.approx(reference.duration, rel=1e-9)
        assert plan.limits_check.satisfied and not math.isnan(plan.duration)
        checked += 1
    assert checked >= 10
