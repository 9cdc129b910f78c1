"""Trapezoidal one-joint profiles with boundary velocities against Ruckig with an unlimited jerk (its second-order profiles):
the minimum time, overshoots included, and "infeasible" for an exact duration only where Ruckig cannot take it either."""

import math

import numpy as np
import pytest
import ruckig

from planner.errors import InfeasibleProblem
from planner.profiles.trapezoidal import minimum_time_profile, profile_with_duration


def ruckig_duration(case, minimum_duration=None):
    """Ruckig's duration (max_jerk = inf); with minimum_duration: that duration exactly when a profile of it exists."""
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit = case
    generator, parameters, trajectory = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    parameters.current_position, parameters.current_velocity, parameters.current_acceleration = [start_position], [start_velocity], [0.0]
    parameters.target_position, parameters.target_velocity, parameters.target_acceleration = [goal_position], [goal_velocity], [0.0]
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = [velocity_limit], [acceleration_limit], [math.inf]
    if minimum_duration is not None:
        parameters.minimum_duration = minimum_duration
    assert generator.calculate(parameters, trajectory) in (ruckig.Result.Working, ruckig.Result.Finished)
    return trajectory.duration


def random_case(rng, short=False):
    start_position = float(rng.uniform(-3.0, 3.0))
    goal_position = start_position + float(rng.uniform(-0.3, 0.3)) if short else float(rng.uniform(-3.0, 3.0))
    velocity_limit, acceleration_limit = (float(x) for x in 10.0 ** rng.uniform(-1.0, 1.0, 2))
    start_velocity, goal_velocity = (float(x) for x in rng.uniform(-velocity_limit, velocity_limit, 2))
    return start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit


def assert_reaches(profile, case, duration=None):
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit = case
    position, velocity, _ = profile.states_at(profile.duration())[:, 0]
    scale = max(abs(start_position), abs(goal_position), 1.0)
    assert position == pytest.approx(goal_position, abs=1e-9 * scale) and velocity == pytest.approx(goal_velocity, abs=1e-9 * velocity_limit)
    assert np.all(np.abs(profile.accelerations) <= acceleration_limit * (1 + 1e-12)) and np.all(profile.durations >= 0.0)
    assert abs(profile.peak_velocity) <= velocity_limit * (1 + 1e-12)
    if duration is not None:
        assert profile.duration() == pytest.approx(duration, rel=1e-12)


def test_minimum_time_with_boundary_velocities_matches_ruckig():
    rng = np.random.default_rng(2020)
    overshoots = 0
    for index in range(600):
        case = random_case(rng, short=index % 2 == 0)
        profile = minimum_time_profile(*case)
        assert profile.duration() == pytest.approx(ruckig_duration(case), rel=1e-9, abs=1e-12)
        assert_reaches(profile, case)
        start_position, goal_position = case[:2]
        overshoots += bool(np.sign(profile.peak_velocity) != np.sign(goal_position - start_position))
    assert overshoots >= 50  # the reversals are among them


def test_a_duration_is_infeasible_only_where_ruckig_cannot_take_it_either():
    rng = np.random.default_rng(2021)
    blocked = built = 0
    for index in range(400):
        case = random_case(rng, short=index % 2 == 0)
        minimum = minimum_time_profile(*case).duration()
        for factor in (1.05, 1.5, 3.0):
            duration = minimum * factor
            reference = ruckig_duration(case, duration)
            try:
                profile = profile_with_duration(*case, duration)
            except InfeasibleProblem as error:
                assert "blocked interval" in error.message
                assert reference > duration * (1 + 1e-9)  # Ruckig jumps past it too: no profile takes exactly that long
                blocked += 1
                continue
            assert_reaches(profile, case, duration)
            assert reference == pytest.approx(duration, rel=1e-9)
            built += 1
    assert blocked >= 10 and built >= 1000
