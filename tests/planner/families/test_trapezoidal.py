"""The trapezoidal (LSPB) family: the closed-form minimum time, against Ruckig with an unlimited jerk, seed 002
Q6's boundary case, synchronization (time, phase, none), a given duration and the bad bodies."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import planner
from planner.errors import InvalidProblem
from planner.profiles.trapezoidal import minimum_time_profile, profile_with_duration

ruckig = pytest.importorskip("ruckig")


def ruckig_duration(start, goal, start_velocity, end_velocity, velocity, acceleration, jerk, synchronization="time"):
    """Ruckig's duration for the joints (arrays (dof,)), with its synchronization."""
    dof = len(start)
    parameters = ruckig.InputParameter(dof)
    parameters.current_position, parameters.target_position = list(map(float, start)), list(map(float, goal))
    parameters.current_velocity, parameters.target_velocity = list(map(float, start_velocity)), list(map(float, end_velocity))
    parameters.max_velocity, parameters.max_acceleration = list(map(float, velocity)), list(map(float, acceleration))
    parameters.max_jerk = list(map(float, jerk))
    parameters.synchronization = {"time": ruckig.Synchronization.Time, "phase": ruckig.Synchronization.Phase}[synchronization]
    trajectory = ruckig.Trajectory(dof)
    result = ruckig.Ruckig(dof).calculate(parameters, trajectory)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished)
    return trajectory


def test_rest_to_rest_duration_is_the_closed_form_with_and_without_a_coast():
    rng = np.random.default_rng(16)
    coasts = triangles = 0
    for _ in range(200):
        dq, V, A = rng.uniform(0.01, 5), rng.uniform(0.1, 3), rng.uniform(0.1, 10)
        dq *= rng.choice([-1, 1])
        plan = planner.trapezoidal([0.0, dq], limits={"velocity": V, "acceleration": A})
        if V * V / A < abs(dq):
            expected, coasts = abs(dq) / V + V / A, coasts + 1
        else:
            expected, triangles = 2 * math.sqrt(abs(dq) / A), triangles + 1
        assert plan.duration == pytest.approx(expected, rel=1e-12)
        assert plan.limits_check.satisfied
        assert plan.trajectory(plan.duration)[0] == pytest.approx(dq, rel=1e-12)
    assert coasts > 20 and triangles > 20


def test_matches_ruckig_with_unlimited_jerk_rest_to_rest_and_with_boundary_velocities():
    rng = np.random.default_rng(7)
    for case in range(200):
        q0, q1 = rng.uniform(-3, 3, 2)
        V, A = rng.uniform(0.2, 3), rng.uniform(0.2, 8)
        v0, v1 = rng.uniform(-V, V, 2) if case % 2 else (0.0, 0.0)
        profile = minimum_time_profile(q0, q1, v0, v1, V, A)
        reference = ruckig_duration([q0], [q1], [v0], [v1], [V], [A], [math.inf])
        assert profile.duration() == pytest.approx(reference.duration, rel=1e-9)
        position, velocity, _ = profile.states_at(profile.duration())
        assert position[0] == pytest.approx(q1, abs=1e-12 * max(1, abs(q1)))
        assert velocity[0] == pytest.approx(v1, abs=1e-12)


def test_seven_joints_time_synchronized_match_ruckig():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q0, q1 = rng.uniform(-2, 2, (2, 7))
        V, A = rng.uniform(0.5, 3, 7), rng.uniform(1, 10, 7)
        plan = planner.trapezoidal([q0, q1], limits={"velocity": V, "acceleration": A})
        reference = ruckig_duration(q0, q1, np.zeros(7), np.zeros(7), V, A, np.full(7, math.inf))
        assert plan.duration == pytest.approx(reference.duration, rel=1e-9)
        assert plan.limits_check.satisfied
        np.testing.assert_allclose(plan.trajectory(plan.duration), q1, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plan.trajectory(plan.duration, 1), 0, atol=1e-12)


def test_seed_002_q6_boundary_case_has_no_coast():
    """A = V^2/dq: the peak velocity V is reached at one instant, half time (seed 002, Q6); just above it a coast appears."""
    dq, V = 2.0, 1.0
    A = V * V / dq
    q6 = planner.trapezoidal([0.0, dq], limits={"velocity": V, "acceleration": A})
    assert q6.duration == pytest.approx(2 * math.sqrt(dq / A), rel=1e-15)  # 4 s
    assert q6.trajectory.segment_count == 2  # accelerate, decelerate: no coast
    assert q6.peaks["velocity"][0][0] == pytest.approx(V, rel=1e-15)
    assert q6.peaks["velocity"][1][0] == pytest.approx(q6.duration / 2, rel=1e-15)
    assert [p["quantity"] for p in q6.solver["binding_phases"]] == ["acceleration"]
    faster = planner.trapezoidal([0.0, dq], limits={"velocity": V, "acceleration": 1.01 * A})
    assert faster.trajectory.segment_count == 3
    coast = [p for p in faster.solver["binding_phases"] if p["quantity"] == "velocity"]
    assert coast and coast[0]["end_time"] - coast[0]["start_time"] == pytest.approx(dq / V - V / (1.01 * A), rel=1e-12)
    assert faster.trajectory.degrees.tolist() == [2, 1, 2]


def test_time_synchronization_reprofiles_every_joint_to_the_slowest_time():
    limits = {"velocity": [1, 1.5, 2], "acceleration": [2, 1, 3]}
    plan = planner.trapezoidal([[0, 0, 0], [1, -2, 0.5]], limits=limits)
    own = [minimum_time_profile(0, g, 0, 0, V, A).duration() for g, V, A in zip([1, -2, 0.5], limits["velocity"], limits["acceleration"])]
    assert plan.solver["minimum_durations"] == [pytest.approx(own, rel=1e-15)]
    assert plan.duration == max(own)
    assert plan.limits_check.satisfied
    np.testing.assert_allclose(plan.trajectory(plan.duration), [1, -2, 0.5], rtol=0, atol=1e-15)
    # re-profiled, not scaled: the faster joints still use their full acceleration
    accelerations = np.abs(plan.peaks["acceleration"][0])
    np.testing.assert_allclose(accelerations, limits["acceleration"], rtol=1e-12)


def test_phase_synchronization_keeps_every_sample_on_the_joint_space_line():
    rng = np.random.default_rng(5)
    for _ in range(20):
        q0, q1 = rng.uniform(-2, 2, (2, 4))
        ratio = rng.uniform(-0.05, 0.05, 2)
        plan = planner.trapezoidal(
            [q0, q1], start_velocity=(ratio[0] * (q1 - q0)).tolist(), end_velocity=(ratio[1] * (q1 - q0)).tolist(),
            limits={"velocity": rng.uniform(1, 3, 4), "acceleration": rng.uniform(1, 10, 4)}, synchronization="phase", samples=1001,
        )  # fmt: skip
        q = plan.trajectory(np.linspace(0, plan.duration, 1001))
        dq = q1 - q0
        s = (q - q0) @ dq / (dq @ dq)
        off = q - q0 - s[:, None] * dq
        assert np.abs(off).max() <= 1e-12 * max(1.0, np.abs(q).max())
        assert plan.limits_check.satisfied


def test_no_synchronization_each_joint_finishes_at_its_own_time_then_holds():
    plan = planner.trapezoidal([[0, 0], [1, 0.2]], limits={"velocity": 1, "acceleration": 2}, synchronization="none")
    fast = minimum_time_profile(0, 0.2, 0, 0, 1, 2).duration()
    assert plan.duration == pytest.approx(1.5)
    assert fast in plan.breaks.tolist()
    later = np.linspace(fast, plan.duration, 50)
    np.testing.assert_array_equal(plan.trajectory(later)[:, 1], 0.2)
    np.testing.assert_array_equal(plan.trajectory(later, 1)[:, 1], 0.0)


def test_a_given_duration_is_met_exactly_within_the_limits():
    rng = np.random.default_rng(11)
    for _ in range(100):
        q0, q1 = rng.uniform(-2, 2, 2)
        V, A = rng.uniform(0.5, 3), rng.uniform(1, 10)
        T = minimum_time_profile(q0, q1, 0, 0, V, A).duration() * rng.uniform(1, 4)
        profile = profile_with_duration(q0, q1, 0, 0, V, A, T)
        assert profile.duration() == pytest.approx(T, rel=1e-15)
        position, velocity, _ = profile.states_at(T)
        assert position[0] == pytest.approx(q1, abs=1e-12)
        assert abs(profile.peak_velocity) <= V * (1 + 1e-12)
    plan = planner.trapezoidal([[0, 0], [1, 3]], duration=2.5, limits={"velocity": 2, "acceleration": 4})
    assert plan.duration == 2.5 and plan.limits_check.satisfied
    free = planner.trapezoidal([0, 1], duration=2.0)  # no limits: the least acceleration, 4 dq / T^2
    assert free.peaks["acceleration"][0][0] == pytest.approx(1.0, rel=1e-9)


def needed(message: str, field: str) -> float:
    return float(re.search(rf"it would need {re.escape(field)} (?:>=|above) ([0-9.e+-]+)", message)[1])


def test_a_duration_too_short_names_the_limit_it_would_need():
    with pytest.raises(InvalidProblem) as error:
        planner.trapezoidal([0, 1], duration=1.2, limits={"velocity": 1, "acceleration": 2})
    assert needed(error.value.message, "limits.acceleration") == pytest.approx(5.0, rel=1e-8)  # 1.2 = 1/1 + 1/A
    check = planner.trapezoidal([0, 1], duration=1.2, limits={"velocity": 1, "acceleration": 5.0 * (1 + 1e-8)})
    assert check.limits_check.satisfied
    with pytest.raises(InvalidProblem) as error:
        planner.trapezoidal([0, 1], duration=0.5, limits={"velocity": 1, "acceleration": 2})
    assert needed(error.value.message, "limits.velocity") == pytest.approx(2.0, rel=1e-6)  # dq/T with an unbounded acceleration


def test_bad_bodies_are_refused_naming_the_rule():
    with pytest.raises(InvalidProblem, match=r"limits\.velocity"):
        planner.trapezoidal([0, 1], limits={"acceleration": 2})
    with pytest.raises(InvalidProblem, match=r"limits\.acceleration"):
        planner.trapezoidal([0, 1])
    with pytest.raises(InvalidProblem, match="collinear"):
        planner.trapezoidal([[0, 0], [1, 1]], start_velocity=[0.1, 0.3], limits={"velocity": 1, "acceleration": 1}, synchronization="phase")
    with pytest.raises(InvalidProblem, match="exceeds the velocity limit"):
        planner.trapezoidal([0, 1], start_velocity=2, limits={"velocity": 1, "acceleration": 1})
    with pytest.raises(InvalidProblem, match="end velocity"):
        planner.trapezoidal([[0, 0], [1, 0.1]], end_velocity=[0.5, 0.1], limits={"velocity": 1, "acceleration": 1}, synchronization="none")
    standstill = planner.trapezoidal([[1, 2], [1, 2]], limits={"velocity": 1, "acceleration": 1})  # not refused: 0 s, as Ruckig
    assert standstill.duration == 0.0 and standstill.trajectory(0.0).tolist() == [1.0, 2.0]


def test_through_vias_the_joints_stop_at_every_via():
    positions = [[0, 0], [1, 0.5], [1, -1], [-0.5, 0]]
    limits = {"velocity": [1, 2], "acceleration": [2, 3]}
    plan = planner.trapezoidal(positions, limits=limits)
    legs = [planner.trapezoidal([a, b], limits=limits).duration for a, b in zip(positions, positions[1:])]
    arrivals = plan.solver["arrival_times"]
    np.testing.assert_allclose(np.diff(arrivals), legs, rtol=1e-14)
    assert plan.duration == pytest.approx(sum(legs), rel=1e-14)
    np.testing.assert_allclose(plan.trajectory(np.array(arrivals)), positions, atol=1e-12)
    np.testing.assert_allclose(plan.trajectory(np.array(arrivals), 1), 0, atol=1e-12)
    assert plan.limits_check.satisfied
    assert len(plan.solver["minimum_durations"]) == 3
    with pytest.raises(InvalidProblem, match="duration is for a single move"):
        planner.trapezoidal(positions, duration=10.0, limits=limits)


def test_blends_through_vias_cut_each_corner_by_the_blend_rule():
    positions = np.array([[0, 0], [1, 0.5], [1, -1], [-0.5, 0]])
    V, A = np.array([1.0, 2.0]), np.array([2.0, 3.0])
    plan = planner.trapezoidal(positions.tolist(), limits={"velocity": V.tolist(), "acceleration": A.tolist()}, stop_at_vias=False)
    assert plan.limits_check.satisfied
    tau = np.array(plan.solver["arrival_times"])
    np.testing.assert_allclose(plan.trajectory(tau[[0, -1]]), positions[[0, -1]], atol=1e-12)  # the ends exactly, at rest
    np.testing.assert_allclose(plan.trajectory(tau[[0, -1]], 1), 0, atol=1e-12)
    inner = plan.trajectory.breaks[1:-1]  # C1 at every piece boundary
    for order in (0, 1):
        left = plan.trajectory(inner - 1e-9, order)
        right = plan.trajectory(inner, order)
        np.testing.assert_allclose(left, right, atol=1e-7 * (10 if order else 1))
    # the lines: leg velocities dq / T; at each via the blend passes q_k + (v_k+1 - v_k) tb_k / 8
    breaks = plan.trajectory.breaks
    lines = [0.5 * (breaks[1 + 2 * k] + breaks[2 + 2 * k]) for k in range(3)]
    v = np.vstack([np.zeros(2), plan.trajectory(np.array(lines), 1), np.zeros(2)])
    tb = np.max(np.abs(np.diff(v, axis=0)) / A, axis=1)
    np.testing.assert_allclose(plan.trajectory(tau[1:-1]), positions[1:-1] + np.diff(v, axis=0)[1:-1] * tb[1:-1, None] / 8, atol=1e-12)
    np.testing.assert_allclose(tb[0], max(np.abs(v[1]) / A), rtol=1e-12)
    stops = planner.trapezoidal(positions.tolist(), limits={"velocity": V.tolist(), "acceleration": A.tolist()})
    assert plan.duration < stops.duration
    with pytest.raises(InvalidProblem, match="stop_at_vias"):
        planner.trapezoidal(positions.tolist(), start_velocity=0.1, limits={"velocity": 1, "acceleration": 1}, stop_at_vias=False)
