"""Double-S one-joint profiles against Ruckig (independent time-optimal solver) and against their own invariants."""

import math

import numpy as np
import pytest
import ruckig

from planner.errors import InfeasibleProblem, InvalidProblem, ShapeNotSupported
from planner.profiles import double_s
from planner.profiles.double_s import Phases, minimum_time_profile, profile_with_duration


def ruckig_trajectory(start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit):
    """Ruckig's time-optimal one-DOF trajectory (zero boundary accelerations)."""
    generator = ruckig.Ruckig(1)
    parameters = ruckig.InputParameter(1)
    parameters.current_position, parameters.current_velocity, parameters.current_acceleration = [start_position], [start_velocity], [0.0]
    parameters.target_position, parameters.target_velocity, parameters.target_acceleration = [goal_position], [goal_velocity], [0.0]
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = [velocity_limit], [acceleration_limit], [jerk_limit]
    trajectory = ruckig.Trajectory(1)
    result = generator.calculate(parameters, trajectory)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished)
    return trajectory


def random_case(rng, boundary_velocities=False):
    start_position, goal_position = rng.uniform(-3.0, 3.0, 2)
    velocity_limit, acceleration_limit, jerk_limit = 10.0 ** rng.uniform(-1.0, 1.0, 3)
    start_velocity, goal_velocity = rng.uniform(-velocity_limit, velocity_limit, 2) if boundary_velocities else (0.0, 0.0)
    return float(start_position), float(goal_position), float(start_velocity), float(goal_velocity), velocity_limit, acceleration_limit, jerk_limit


def assert_matches_ruckig(case, profile, samples=50):
    """Duration to 1e-9 relative; position and velocity at `samples` instants to 1e-8 of the case's scale. Returns the errors."""
    trajectory = ruckig_trajectory(*case)
    duration_error = abs(profile.duration() - trajectory.duration) / max(trajectory.duration, 1e-300)
    assert duration_error <= 1e-9, (case, profile.duration(), trajectory.duration)
    times = np.linspace(0.0, trajectory.duration, samples)
    reference = np.array([[state[0] for state in trajectory.at_time(t)[:2]] for t in times])
    position, velocity, _ = profile.states_at(times)
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit = case[:5]
    position_scale = max(abs(start_position), abs(goal_position), abs(goal_position - start_position))
    position_error = np.max(np.abs(position - reference[:, 0])) / position_scale
    velocity_error = np.max(np.abs(velocity - reference[:, 1])) / velocity_limit
    assert position_error <= 1e-8 and velocity_error <= 1e-8, (case, position_error, velocity_error)
    return duration_error, position_error, velocity_error


def assert_sound(profile, case, duration=None):
    """Ends at the goal state (1e-12), continuous at the breaks (1e-12), peaks within the limits (1e-12 relative)."""
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit = case
    states = profile.break_states()
    # the positions the motion reaches (an overshoot-and-return travels past both ends): the rounding of its integration
    position_scale = max(abs(start_position), abs(goal_position), abs(goal_position - start_position), float(np.max(np.abs(states[:, 0]))), 1e-300)
    assert np.all(profile.durations >= 0.0)
    assert np.all(np.abs(profile.jerks) <= jerk_limit * (1 + 1e-15))
    assert abs(states[-1, 0] - goal_position) <= 1e-12 * position_scale
    assert abs(states[-1, 1] - goal_velocity) <= 1e-12 * velocity_limit
    assert abs(states[-1, 2]) <= 1e-12 * acceleration_limit
    assert abs(profile.peak_velocity) <= velocity_limit * (1 + 1e-12)
    assert abs(profile.peak_acceleration) <= acceleration_limit * (1 + 1e-12)
    if duration is not None:
        assert abs(profile.duration() - duration) <= 1e-12 * duration
    # continuity: the polynomial of phase i evaluated at its end equals the start of phase i + 1
    coefficients, durations = profile.coefficients(), profile.durations
    for index in range(6):
        c, tau = coefficients[index], durations[index]
        end = (c[0] + tau * (c[1] + tau * (c[2] + tau * c[3])), c[1] + tau * (2 * c[2] + 3 * tau * c[3]), 2 * c[2] + 6 * c[3] * tau)
        following = coefficients[index + 1]
        assert abs(end[0] - following[0]) <= 1e-12 * position_scale
        assert abs(end[1] - following[1]) <= 1e-12 * velocity_limit
        assert abs(end[2] - 2 * following[2]) <= 1e-12 * acceleration_limit
    # dense sampling never leaves the limits (velocity extremes are at the breaks, checked against samples here)
    _, velocity, acceleration = profile.states_at(np.linspace(0.0, profile.duration(), 2001))
    assert np.max(np.abs(velocity)) <= velocity_limit * (1 + 1e-12)
    assert np.max(np.abs(acceleration)) <= acceleration_limit * (1 + 1e-12)


def test_rest_to_rest_matches_ruckig_on_random_cases():
    rng = np.random.default_rng(16)
    worst = np.zeros(3)
    for _ in range(250):
        case = random_case(rng)
        profile = minimum_time_profile(*case)
        worst = np.maximum(worst, assert_matches_ruckig(case, profile))
        assert_sound(profile, case)
    assert np.all(worst <= [1e-9, 1e-8, 1e-8])


def test_boundary_velocities_match_ruckig_on_random_feasible_cases():
    rng = np.random.default_rng(61)
    compared = 0
    for _ in range(400):
        case = random_case(rng, boundary_velocities=True)
        try:
            profile = minimum_time_profile(*case)
        except InfeasibleProblem:
            continue
        assert_matches_ruckig(case, profile)
        assert_sound(profile, case)
        compared += 1
    assert compared >= 300


def test_without_constant_acceleration_phase():
    # V = 10, A = 10, J = 1, dq = 1: A is never reached (peak acceleration sqrt(vp J) < A), nor V
    case = (0.0, 1.0, 0.0, 0.0, 10.0, 10.0, 1.0)
    profile = minimum_time_profile(*case)
    assert profile.durations[1] == 0.0 and profile.durations[5] == 0.0 and profile.durations[3] == 0.0
    peak = (1.0 * math.sqrt(1.0) / 2.0) ** (2.0 / 3.0)  # D(vp) = 2 vp sqrt(vp/J) = dq
    assert profile.duration() == pytest.approx(4.0 * math.sqrt(peak / 1.0), rel=1e-14)
    assert abs(profile.peak_acceleration) < 10.0
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)


def test_without_cruise_with_constant_acceleration():
    # V = 10 not reached, A = 1 reached (J = 10): vp^2/A + vp A/J = dq
    case = (1.0, -4.0, 0.0, 0.0, 10.0, 1.0, 10.0)
    profile = minimum_time_profile(*case)
    assert profile.durations[3] == 0.0 and profile.durations[1] > 0.0
    peak = (-0.1 + math.sqrt(0.01 + 4 * 5.0)) / 2.0
    assert profile.peak_velocity == pytest.approx(-peak, rel=1e-14)
    assert profile.peak_acceleration == pytest.approx(-1.0, rel=1e-14)
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)


def test_with_cruise_duration_is_the_closed_form():
    # every limit reached: T = dq/V + V/A + A/J (rest to rest, V J >= A^2)
    case = (0.0, 10.0, 0.0, 0.0, 1.0, 0.5, 2.0)
    profile = minimum_time_profile(*case)
    assert profile.duration() == pytest.approx(10.0 / 1.0 + 1.0 / 0.5 + 0.5 / 2.0, rel=1e-14)
    assert profile.peak_velocity == pytest.approx(1.0, rel=1e-15)
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)


def test_zero_displacement_rest_to_rest_has_zero_duration():
    profile = minimum_time_profile(0.7, 0.7, 0.0, 0.0, 1.0, 2.0, 3.0)
    assert profile.duration() == 0.0
    assert np.all(profile.break_states()[-1] == [0.7, 0.0, 0.0])
    assert ruckig_trajectory(0.7, 0.7, 0.0, 0.0, 1.0, 2.0, 3.0).duration == pytest.approx(0.0, abs=1e-12)
    position, velocity, acceleration = profile.states_at(np.array([0.0, 1.0]))
    assert np.all(position == 0.7) and np.all(velocity == 0.0) and np.all(acceleration == 0.0)


@pytest.mark.parametrize("start_velocity, goal_velocity", [(0.5, -0.2), (-0.3, 0.8), (0.4, -0.4), (0.0, 0.6), (-0.9, 0.0)])
def test_zero_displacement_with_a_velocity_change(start_velocity, goal_velocity):
    case = (0.2, 0.2, start_velocity, goal_velocity, 1.0, 1.5, 2.0)
    profile = minimum_time_profile(*case)
    assert profile.duration() > 0.0
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)
    if start_velocity != -goal_velocity:  # v1 = -v0: the direct change covers 0 already, nothing to cruise on
        longer = profile_with_duration(*case, 3.0 * profile.duration())
        assert_sound(longer, case, duration=3.0 * profile.duration())


def test_both_velocity_changes_reach_the_acceleration_limit():
    # boundary velocities, A^2/J = 0.1 much less than both changes: the quadratic branch; V not reached
    case = (0.0, 5.0, 0.5, 0.2, 10.0, 1.0, 10.0)
    profile = minimum_time_profile(*case)
    assert profile.durations[1] > 0.0 and profile.durations[5] > 0.0 and profile.durations[3] == 0.0
    peak = profile.peak_velocity  # vp^2 + (A^2/J) vp + A c = 0, c = (u0 + u1) A/(2J) - (u0^2 + u1^2)/(2A) - dq
    assert peak**2 + 0.1 * peak + (0.7 / 20.0 - 0.29 / 2.0 - 5.0) == pytest.approx(0.0, abs=1e-13)
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)


def test_boundary_velocity_at_the_limit_cruises():
    # start and goal at V in the direction of motion: cruise only, T = dq/V
    profile = minimum_time_profile(0.0, 3.0, 2.0, 2.0, 2.0, 1.0, 1.0)
    assert profile.duration() == pytest.approx(1.5, rel=1e-15)
    assert np.count_nonzero(profile.durations) == 1


def test_infeasible_boundary_velocities_name_the_field():
    with pytest.raises(InfeasibleProblem, match="start_velocity 1.5 exceeds velocity_limit 1") as error:
        minimum_time_profile(0.0, 1.0, 1.5, 0.0, 1.0, 1.0, 1.0)
    assert error.value.errors[0]["loc"] == ("start_velocity",)
    with pytest.raises(InvalidProblem, match="jerk_limit must be a finite number > 0"):
        minimum_time_profile(0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0)


def test_overshoot_and_return_when_stopping_passes_the_goal():
    # stopping from 1 with A = J = 1 takes 2 s and covers 1 > 0.5: the time-optimal motion passes 0.5 and comes back
    case = (0.0, 0.5, 1.0, 0.0, 1.0, 1.0, 1.0)
    profile = minimum_time_profile(*case)
    assert np.min(profile.break_states()[:, 1]) < 0.0  # the velocity changes sign: the return
    assert np.max(profile.break_states()[:, 0]) > 0.5 + 1e-3
    assert_matches_ruckig(case, profile)
    assert_sound(profile, case)
    trajectory = ruckig_trajectory(*case)
    assert max(trajectory.at_time(t)[0][0] for t in np.linspace(0.0, trajectory.duration, 401)) > 0.5 + 1e-3


def overshooting_case(rng):
    """A random case whose direct velocity change covers more than the displacement (in its direction): an overshoot."""
    while True:
        case = random_case(rng, boundary_velocities=True)
        start_position, _, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit = case
        direct = minimum_time_profile(0.0, 1e9 * np.sign(start_velocity + goal_velocity or 1.0), start_velocity, goal_velocity, velocity_limit,
                                      acceleration_limit, jerk_limit)  # fmt: skip
        # the distance of the fastest change v0 -> v1 alone, mean velocity times its time (symmetric acceleration)
        change = abs(start_velocity - goal_velocity)
        full = acceleration_limit**2 / jerk_limit
        time = change / acceleration_limit + acceleration_limit / jerk_limit if change >= full else 2.0 * math.sqrt(change / jerk_limit)
        distance = 0.5 * (start_velocity + goal_velocity) * time
        if direct.duration() > 0.0 and abs(distance) > 1e-3:
            goal = start_position + distance * rng.uniform(-0.5, 0.95)  # short of the direct change's distance, or behind the start
            return (start_position, float(goal), *case[2:])


def test_overshoot_and_return_matches_ruckig_on_random_cases():
    rng = np.random.default_rng(1616)
    reversed_ = 0
    for _ in range(300):
        case = overshooting_case(rng)
        profile = minimum_time_profile(*case)
        assert_matches_ruckig(case, profile)
        assert_sound(profile, case)
        states = profile.break_states()
        reversed_ += bool(np.any(np.sign(states[1:-1, 1]) != np.sign(states[0, 1])))
    assert reversed_ >= 100  # most of them turn back: the shape this covers


def test_zero_displacement_moving_start_and_goal_match_ruckig():
    rng = np.random.default_rng(17)
    for _ in range(100):
        case = random_case(rng, boundary_velocities=True)
        case = (case[0], case[0], *case[2:])
        profile = minimum_time_profile(*case)
        assert_matches_ruckig(case, profile)
        assert_sound(profile, case)


def test_phases_evaluation_matches_its_coefficients_and_breaks():
    profile = minimum_time_profile(0.0, 10.0, 0.0, 0.0, 1.0, 0.5, 2.0)
    assert isinstance(profile, Phases)
    breaks = profile.breaks()
    assert breaks.shape == (8,) and breaks[0] == 0.0 and breaks[-1] == pytest.approx(profile.duration(), rel=1e-15)
    coefficients = profile.coefficients()
    assert coefficients.shape == (7, 4)
    assert coefficients[3, 2] == 0.0 and coefficients[3, 3] == 0.0  # cruise: degree 1
    assert coefficients[1, 3] == 0.0 and coefficients[5, 3] == 0.0  # constant acceleration: degree 2
    # velocity from states_at against a central difference of the position
    times, step = np.linspace(0.1, profile.duration() - 0.1, 200), 1e-6
    position_after, position_before = profile.states_at(times + step)[0], profile.states_at(times - step)[0]
    assert np.allclose((position_after - position_before) / (2 * step), profile.states_at(times)[1], atol=1e-7)


def test_profile_with_duration_rest_to_rest_from_minimum_to_five_times():
    rng = np.random.default_rng(7)
    for _ in range(60):
        case = random_case(rng)
        minimum = minimum_time_profile(*case).duration()
        for factor in (1.0, 1.0 + 1e-9, 1.01, 1.3, 2.0, 3.7, 5.0):
            profile = profile_with_duration(*case, minimum * factor)
            assert_sound(profile, case, duration=minimum * factor)
            if factor > 1.0 + 1e-6:
                assert abs(profile.peak_velocity) < abs(minimum_time_profile(*case).peak_velocity)


def ruckig_duration_at_least(case, duration):
    """Ruckig's duration with minimum_duration set (its synchronization step): `duration` exactly when a profile of that
    duration exists within the limits, else longer (a blocked interval)."""
    return ruckig_at_least(case, duration).duration


def test_profile_with_duration_with_boundary_velocities():
    rng = np.random.default_rng(8)
    built = unsupported = 0
    for index in range(300):
        case = random_case(rng, boundary_velocities=True)
        if index % 3 == 0:  # short moves: overshoots, backward cruises
            case = (case[0], case[0] + float(rng.uniform(-0.2, 0.2)), *case[2:])
        minimum = minimum_time_profile(*case).duration()
        for factor in (1.0, 1.2, 2.0, 5.0, 30.0):
            try:
                profile = profile_with_duration(*case, minimum * factor)
            except ShapeNotSupported as error:  # never InfeasibleProblem at or above the (true) minimum
                assert error.errors[0]["loc"] == ("duration",) and "give a duration nearer one of those" in error.message
                nearest = error.errors[0]["nearest_durations"]
                assert nearest and all(f"{t:.9g} s" in error.message for t in nearest)
                for t in nearest:  # the durations it names are built
                    assert_sound(profile_with_duration(*case, t), case, duration=t)
                unsupported += 1
                continue
            assert_sound(profile, case, duration=minimum * factor)
            built += 1
    assert built >= 1350 and unsupported <= 100


LOWER_PLATEAU_CASE = (
    -2.5193487742278236,
    -1.2441214050563982,
    -0.31139712075908976,
    1.8143297707192976,
    3.0375443832603053,
    6.144488351212161,
    4.94391453961934,
)
"""1.2 x its minimum duration is no change-cruise-change profile (full plateaus, cruise at one velocity); Ruckig takes it with
acceleration peaks below the limit (2.16 and 2.43 of 6.14)."""

REFUSED_CASE = (
    2.7249080211998544,
    1.7792766628105827,
    -2.104125065210242,
    -1.6832513741056947,
    2.203815676171384,
    4.898309055123789,
    7.542297467830375,
)
"""1.7 x its minimum duration no jerk-limited profile takes (Ruckig's next is about 2.54 s)."""


def ruckig_at_least(case, duration):
    """Ruckig's Trajectory with minimum_duration = duration (one joint, zero boundary accelerations)."""
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit = case
    generator, parameters, trajectory = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    parameters.current_position, parameters.current_velocity, parameters.current_acceleration = [start_position], [start_velocity], [0.0]
    parameters.target_position, parameters.target_velocity, parameters.target_acceleration = [goal_position], [goal_velocity], [0.0]
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = [velocity_limit], [acceleration_limit], [jerk_limit]
    parameters.minimum_duration = duration
    assert generator.calculate(parameters, trajectory) in (ruckig.Result.Working, ruckig.Result.Finished)
    return trajectory


def path_errors_against(trajectory, profile, case, samples=50):
    """(position error of the case's position scale, velocity error of V) against Ruckig's at_time at `samples` instants."""
    times = np.linspace(0.0, trajectory.duration, samples)
    reference = np.array([[state[0] for state in trajectory.at_time(t)[:2]] for t in times])
    position, velocity, _ = profile.states_at(times)
    position_scale = max(abs(case[0]), abs(case[1]), abs(case[1] - case[0]))
    return float(np.max(np.abs(position - reference[:, 0]))) / position_scale, float(np.max(np.abs(velocity - reference[:, 1]))) / case[4]


def test_duration_with_lower_acceleration_plateaus_is_built_as_ruckig_takes_it():
    case = LOWER_PLATEAU_CASE
    duration = 1.2 * minimum_time_profile(*case).duration()
    trajectory = ruckig_at_least(case, duration)
    assert trajectory.duration == pytest.approx(duration, rel=1e-12)
    profile = profile_with_duration(*case, duration)
    assert_sound(profile, case, duration=duration)
    assert max(path_errors_against(trajectory, profile, case)) <= 1e-12
    # not a full-plateau shape: the acceleration peaks stay below the limit
    assert 0.2 * case[5] < abs(profile.peak_acceleration) < 0.5 * case[5]


def test_duration_ruckig_refuses_too_is_shape_not_supported_naming_both():
    case = REFUSED_CASE
    duration = 1.7 * minimum_time_profile(*case).duration()
    ruckig_duration = ruckig_at_least(case, duration).duration
    assert ruckig_duration > duration * (1 + 1e-3)
    with pytest.raises(ShapeNotSupported, match="per Ruckig's calculation too") as error:
        profile_with_duration(*case, duration)
    assert not isinstance(error.value, InfeasibleProblem) and error.value.kind == "shape_not_supported"
    details = error.value.errors[0]
    assert details["loc"] == ("duration",) and details["ruckig_duration"] == pytest.approx(ruckig_duration, rel=1e-12)
    assert f"it gives {ruckig_duration:.9g} s instead" in error.value.message
    for t in details["nearest_durations"]:  # the durations it names are built
        assert_sound(profile_with_duration(*case, t), case, duration=t)
    assert max(details["nearest_durations"]) == pytest.approx(ruckig_duration, rel=1e-9)  # the blocked interval's end agrees


def exact_duration_case(rng, index):
    case = random_case(rng, boundary_velocities=True)
    if index % 3 == 0:  # short moves: overshoots, backward cruises
        case = (case[0], case[0] + float(rng.uniform(-0.2, 0.2)), *case[2:])
    return case, minimum_time_profile(*case).duration() * float(rng.uniform(1.0, 3.0))


def same_phases(profile, trajectory) -> bool:
    """Whether the profile has Ruckig's phases (durations to 1e-9 of the duration, the same jerks): then one motion."""
    phases = trajectory.profiles[0][0]
    return bool(
        np.allclose(profile.durations, phases.t, rtol=0.0, atol=1e-9 * trajectory.duration) and np.allclose(profile.jerks, phases.j, rtol=1e-12)
    )


def test_exact_durations_ruckig_takes_are_built_on_random_cases(monkeypatch):
    """Every exact duration Ruckig takes (to 1e-9) is built with that duration, ending at the goal within the limits;
    ShapeNotSupported only where Ruckig's duration differs. Profiles with Ruckig's phases (all those taken from its shapes)
    match its at_time at 50 instants to 1e-8; the others (another motion of the same duration) only in duration, end, limits."""
    taken = []
    original = double_s._ruckig_profile

    def recording(*arguments):
        profile, found = original(*arguments)
        taken.append(profile)
        return profile, found

    monkeypatch.setattr(double_s, "_ruckig_profile", recording)
    rng = np.random.default_rng(1616)
    refused = compared = 0
    worst = [0.0, 0.0]  # position, velocity errors of the profiles taken from Ruckig
    for index in range(2400):
        case, duration = exact_duration_case(rng, index)
        trajectory = ruckig_at_least(case, duration)
        ruckig_takes = abs(trajectory.duration - duration) <= 1e-9 * duration
        try:
            profile = profile_with_duration(*case, duration)
        except ShapeNotSupported as error:
            assert not ruckig_takes, (case, duration)
            assert error.errors[0]["ruckig_duration"] == pytest.approx(trajectory.duration, rel=1e-12)
            refused += 1
            continue
        assert_sound(profile, case, duration=duration)
        from_ruckig = bool(taken) and taken[-1] is profile
        if from_ruckig:
            assert same_phases(profile, trajectory)
        if same_phases(profile, trajectory):
            position_error, velocity_error = path_errors_against(trajectory, profile, case)
            assert position_error <= 1e-8 and velocity_error <= 1e-8, (case, duration, position_error, velocity_error)
            compared += 1
            if from_ruckig:
                worst = [max(worst[0], position_error), max(worst[1], velocity_error)]
    built_from_ruckig = sum(profile is not None for profile in taken)
    # the seed's figures: of 2400 cases 39 no jerk-limited profile takes, 15 only Ruckig's shapes (lower plateaus) take (54 refused before)
    assert (refused, built_from_ruckig) == (39, 15) and len(taken) == refused + built_from_ruckig
    assert compared == 2360 and max(worst) <= 1e-12  # Ruckig's own phases, polished: its at_time to rounding


def test_long_durations_cruise_backward_when_a_stop_passes_the_goal():
    # v0 = v1 = 0.8 over 0.1 (V = A = J = 1): stopping alone covers 0.8 > 0.1, so a slow forward cruise would pass the goal; a
    # backward cruise (the joint returns to the goal from beyond it) makes the move as long as asked, from about 5.12 s
    case = (0.0, 0.1, 0.8, 0.8, 1.0, 1.0, 1.0)
    minimum = minimum_time_profile(*case)
    assert_matches_ruckig(case, minimum)
    assert minimum.duration() == pytest.approx(0.125, rel=0.01)  # nearly a cruise at 0.8: 0.1 / 0.8
    for duration in (5.2, 8.0, 60.0):
        profile = profile_with_duration(*case, duration)
        assert_sound(profile, case, duration=duration)
        assert profile.durations[3] > 0.0 and profile.break_states()[3, 1] < 0.0  # the cruise runs backward
        assert np.max(profile.break_states()[:, 0]) > 0.1  # past the goal, then back
        assert ruckig_duration_at_least(case, duration) == pytest.approx(duration, rel=1e-9)
    with pytest.raises(ShapeNotSupported, match="nearest durations built: 5.12"):
        profile_with_duration(*case, 1.0)


def test_profile_with_duration_zero_displacement_stands_still():
    profile = profile_with_duration(0.3, 0.3, 0.0, 0.0, 1.0, 1.0, 1.0, 2.5)
    assert profile.duration() == 2.5
    position, velocity, _ = profile.states_at(np.linspace(0.0, 2.5, 11))
    assert np.all(position == 0.3) and np.all(velocity == 0.0)


def test_too_short_duration_names_the_velocity_limit_needed():
    # dq = 10, V = A = J = 1: minimum 12 s; in 10.5 s a cruise at vp with vp/A + A/J + dq/vp = 10.5
    with pytest.raises(InfeasibleProblem, match="velocity_limit ([0-9.]+) would be needed") as error:
        profile_with_duration(0.0, 10.0, 0.0, 0.0, 1.0, 1.0, 1.0, 10.5)
    needed = float(error.value.message.split("velocity_limit ")[1].split(" ")[0])
    assert needed == pytest.approx((9.5 - math.sqrt(9.5**2 - 40.0)) / 2.0, rel=1e-8)  # root of vp^2 - 9.5 vp + 10 = 0
    assert minimum_time_profile(0.0, 10.0, 0.0, 0.0, needed * (1 + 1e-9), 1.0, 1.0).duration() <= 10.5


def test_too_short_duration_without_cruise_names_acceleration_and_jerk():
    # dq = 1, V = A = J = 1: no cruise, minimum 4 (1/2)^(1/3) s; only scaling the jerk (and the rest) helps
    with pytest.raises(InfeasibleProblem, match="jerk_limit 32, acceleration_limit 8 and velocity_limit 2 would be needed") as error:
        profile_with_duration(0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    assert error.value.errors[0]["loc"] == ("duration",)
    assert minimum_time_profile(0.0, 1.0, 0.0, 0.0, 2.0, 8.0, 32.0).duration() == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("factor", [1.0, 1.5, 100.0])
def test_short_jerk_phases_survive_a_long_cruise(factor):
    # jerk phases of 7.5e-6 s beside a cruise of 4.3e5 s (x factor): they carry the acceleration and must stay
    case = (-818.0166840606714, 688.4194777254693, 0.0, 0.0, 0.003496040255710228, 0.00584192974135717, 777.2287755404288)
    minimum = minimum_time_profile(*case)
    assert 0.0 < minimum.durations[0] < 1e-10 * minimum.duration()
    profile = profile_with_duration(*case, minimum.duration() * factor)
    assert np.all(profile.durations[[0, 2, 4, 6]] > 0.0)
    if factor == 100.0:
        assert profile.durations[0] < 1e-12 * profile.duration()  # below the duration-relative rounding threshold, still kept
    assert_sound(profile, case, duration=minimum.duration() * factor)


def test_too_short_duration_with_boundary_velocities_names_acceleration_and_jerk():
    case = (0.0, 1.0, 0.3, 0.2, 1.0, 2.0, 5.0)
    minimum = minimum_time_profile(*case).duration()
    with pytest.raises(InfeasibleProblem, match="acceleration_limit ([0-9.]+) and jerk_limit ([0-9.]+) would be needed") as error:
        profile_with_duration(*case, 0.8 * minimum)
    words = error.value.message.split()
    acceleration, jerk = float(words[words.index("acceleration_limit") + 1]), float(words[words.index("jerk_limit") + 1])
    assert (acceleration / 2.0) ** 1.5 == pytest.approx(jerk / 5.0, rel=1e-7)  # A k^2, J k^3
    assert minimum_time_profile(*case[:5], acceleration, jerk).duration() == pytest.approx(0.8 * minimum, rel=1e-7)


def test_time_synchronization_steps_past_a_duration_no_shape_takes():
    # joint 0 cannot take 1.7 x its minimum, per Ruckig too (test above); joint 1 (rest to rest, no cruise, no
    # constant acceleration: T = 4 (dq / (2 J))^(1/3)) is made exactly that slow: the common duration moves to the first
    # one both joints take, never an "infeasible" answer
    import planner

    case = REFUSED_CASE
    slowest = 1.7 * minimum_time_profile(*case).duration()
    jerk = 0.5 * (4.0 / slowest) ** 3
    assert minimum_time_profile(0.0, 1.0, 0.0, 0.0, 100.0, 100.0, jerk).duration() == pytest.approx(slowest, rel=1e-12)
    with pytest.raises(ShapeNotSupported):
        profile_with_duration(*case, slowest)
    body = {
        "method": "double_s",
        "positions": [[case[0], 0.0], [case[1], 1.0]],
        "start_velocity": [case[2], 0.0],
        "end_velocity": [case[3], 0.0],
        "limits": {"velocity": [case[4], 100.0], "acceleration": [case[5], 100.0], "jerk": [case[6], jerk]},
    }
    plan = planner.solve(body)
    assert plan.duration > slowest * (1 + 1e-9)
    assert plan.solver["minimum_durations"][0][1] == pytest.approx(slowest, rel=1e-12)
    assert_sound(profile_with_duration(*case, plan.duration), case, duration=plan.duration)  # joint 0 is built at the common duration
    end = plan.trajectory(plan.trajectory.end_time)
    assert end == pytest.approx([case[1], 1.0], abs=1e-12)
    assert plan.trajectory(plan.trajectory.end_time, nu=1) == pytest.approx([case[3], 0.0], abs=1e-12)
    assert plan.limits_check.satisfied


def test_time_synchronization_builds_a_joint_only_ruckigs_shapes_take(monkeypatch):
    # 3 joints with boundary velocities: joint 1 (rest to rest, T = 4 (dq / (2 J))^(1/3)) is the slowest, at 1.2 x joint 0's
    # minimum, which joint 0 takes only with lower acceleration plateaus; all end together at that duration
    import planner

    case = LOWER_PLATEAU_CASE
    slowest = 1.2 * minimum_time_profile(*case).duration()
    jerk = 0.5 * (4.0 / slowest) ** 3
    third = (0.5, -0.3, 0.4, -0.2, 2.0, 3.0, 20.0)
    assert minimum_time_profile(*third).duration() < slowest
    body = {
        "method": "double_s",
        "positions": [[case[0], 0.0, third[0]], [case[1], 1.0, third[1]]],
        "start_velocity": [case[2], 0.0, third[2]],
        "end_velocity": [case[3], 0.0, third[3]],
        "limits": {"velocity": [case[4], 100.0, third[4]], "acceleration": [case[5], 100.0, third[5]], "jerk": [case[6], jerk, third[6]]},
    }
    plan = planner.solve(body)
    assert plan.duration == pytest.approx(slowest, rel=1e-12)
    trajectory = ruckig_at_least(case, plan.duration)
    times = np.linspace(0.0, plan.duration, 50)
    reference = np.array([[state[0] for state in trajectory.at_time(t)[:2]] for t in times])
    position = np.array([plan.trajectory(t)[0] for t in times])
    velocity = np.array([plan.trajectory(t, nu=1)[0] for t in times])
    assert np.max(np.abs(position - reference[:, 0])) <= 1e-9 and np.max(np.abs(velocity - reference[:, 1])) <= 1e-9
    end = plan.trajectory(plan.trajectory.end_time)
    assert end == pytest.approx([case[1], 1.0, third[1]], abs=1e-12)
    assert plan.trajectory(plan.trajectory.end_time, nu=1) == pytest.approx([case[3], 0.0, third[3]], abs=1e-12)
    assert plan.limits_check.satisfied
    # without Ruckig's shapes joint 0 blocks that duration: the common duration moves past it
    monkeypatch.setattr(double_s, "_ruckig_profile", lambda *arguments: (None, None))
    assert planner.solve(body).duration > slowest * (1 + 1e-9)
