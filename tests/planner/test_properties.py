"""Property tests (hypothesis) on the planner: random valid problems give continuous, interpolating motions
whose exact peaks bound dense samples and whose scaling meets the limits; random invalid bodies raise
the typed error and nothing else."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.errors import SolverFailure
from planner.sampling import sample_times

PROFILE = settings(max_examples=60, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@st.composite
def valid_problem(draw):
    method = draw(st.sampled_from(["cubic_spline", "four_three_four", "quintic", "via_points"]))
    dof = draw(st.integers(1, 4))
    n = {"four_three_four": 4, "quintic": 2}.get(method) or draw(st.integers(2, 9))
    steps = draw(st.lists(st.floats(0.01, 10.0), min_size=n - 1, max_size=n - 1))
    times = np.cumsum([draw(st.floats(-5, 5))] + steps).tolist()
    positions = [[draw(finite) for _ in range(dof)] for _ in range(n)]
    body = {"method": method, "times": times}
    if method == "quintic":
        body.update(start={"position": positions[0]}, goal={"position": positions[1], "velocity": [draw(finite) for _ in range(dof)]})
    else:
        body["positions"] = positions
    if method == "cubic_spline":
        body["boundary"] = draw(st.sampled_from(["clamped", "natural", "periodic"]))
        if body["boundary"] == "periodic":
            positions[-1] = positions[0]
    if method == "via_points":
        body["degree"] = draw(st.sampled_from([3, 5]))
    body["limits"] = {"velocity": draw(st.floats(0.1, 1e3)), "acceleration": draw(st.floats(0.1, 1e4)), "jerk": draw(st.floats(0.1, 1e5))}
    return body


@PROFILE
@given(valid_problem())
def test_valid_problems_interpolate_continuously_and_peaks_bound_samples(body):
    problem = planner.parse_problem(body)
    trajectory = planner.solve(problem, time_scaling="none").trajectory
    scale = max(1.0, float(np.abs(problem.knot_positions).max()))
    knots = trajectory.knot_values(0)
    np.testing.assert_allclose(knots[[0, -1]], problem.knot_positions[[0, -1]], atol=1e-7 * scale)
    if body["method"] != "quintic":
        np.testing.assert_allclose(knots, problem.knot_positions, atol=1e-7 * scale)
    for order in range(3):  # C2 at every break, for every family
        d = trajectory.derivative_coefficients(order)
        np.testing.assert_allclose(d[:-1].sum(axis=2), d[1:, :, 0], atol=1e-7 * max(1.0, np.abs(d).max()))
    value, _ = trajectory.peaks((1, 2, 3))
    t = np.linspace(trajectory.start_time, trajectory.end_time, 4001)
    for i, r in enumerate((1, 2, 3)):
        dense = np.abs(trajectory(t, r)).max(axis=0)
        assert np.all(np.abs(value[i]) >= dense * (1 - 1e-9) - 1e-12)


@PROFILE
@given(valid_problem())
def test_scaling_meets_the_limits(body):
    try:
        result = planner.plan({**body, "time_scaling": "apply", "samples": 2001})
    except SolverFailure as error:  # a tiny motion: its scaled higher derivatives (divided by factor^4, factor^5) overflow
        factor = planner.solve(body).time_scaling.factor
        assert "overflows" in str(error) and factor < 1e-50, (factor, error)
        return
    assert result["limits_check"]["satisfied"]
    for quantity, limit in body["limits"].items():
        exact = max(abs(p["value"]) for p in result["peaks"][quantity])
        assert exact <= limit * (1 + 1e-9)
        assert np.abs(np.array(result["samples"][quantity])).max() <= limit * (1 + 1e-9)
    binding = result["time_scaling"]["binding"]
    if binding is not None:
        touched = next(p for p in result["peaks"][binding["quantity"]] if p["joint"] == binding["joint"])
        assert abs(abs(touched["value"]) / body["limits"][binding["quantity"]] - 1) < 1e-9


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(10**6), 10**6) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5),
    max_leaves=20,
)
keys = st.sampled_from(
    [
        "method",
        "times",
        "positions",
        "limits",
        "samples",
        "sample_period",
        "basis",
        "time_scaling",
        "boundary",
        "start",
        "goal",
        "degree",
        "minimize",
        "enforce_limits",
        "start_velocity",
        "end_acceleration",
        "joint_names",
        "profile_format",
    ]
)


@st.composite
def mutated_body(draw):
    body = dict(draw(valid_problem()))
    for _ in range(draw(st.integers(1, 3))):
        body[draw(keys)] = draw(json_values)
    return body


@PROFILE
@given(st.one_of(json_values, mutated_body()))
def test_invalid_bodies_raise_the_typed_error_only(body):
    try:
        result = planner.plan(body)
    except planner.PlannerError as error:
        assert error.message and error.errors
        return
    # accepted mutations must still give finite numbers everywhere
    assert np.all(np.isfinite(result["breaks"])) and np.isfinite(result["duration"])


@st.composite
def sampled_interval(draw):
    """A plan body over [start, start + duration] with a sample_period from 1e-4.9 to 1e12 times the duration,
    kept to at most the sample cap; times far from 0 included."""
    start = draw(st.one_of(st.just(0.0), st.floats(-1e6, 1e6)))
    duration = draw(st.floats(1e-3, 1e4))
    kind = draw(st.sampled_from(["any", "longer", "near a divisor"]))
    if kind == "near a divisor":  # duration / period within 1e-9 of a whole number: the last step lands near the end
        period = duration / draw(st.integers(1, 5000)) * (1 + draw(st.floats(-1e-9, 1e-9)))
    else:
        period = duration * 10 ** draw(st.floats(-4.9, 12) if kind == "any" else st.floats(9, 12))
    period = min(period, 1e9)  # the cap on any number
    return {"method": "cubic_spline", "times": [start, start + duration], "positions": [0.0, 1.0], "sample_period": period}


@PROFILE
@given(sampled_interval())
def test_samples_start_at_the_start_end_at_the_end_and_step_at_most_the_period(body):
    """Defect 8 (sample_period >= 1e9 x duration gave time [end] only): first == start, last == end, strictly
    increasing, every step at most the period (up to the rounding of times of that magnitude)."""
    problem = planner.parse_problem(body)
    start, end = float(problem.knot_times[0]), float(problem.knot_times[-1])
    times = sample_times(problem, start, end)
    assert times[0] == start and times[-1] == end
    steps = np.diff(times)
    assert np.all(steps > 0)
    rounding = 4 * np.spacing(max(abs(start), abs(end)))
    assert np.all(steps <= body["sample_period"] * (1 + 1e-12) + rounding)


def test_a_period_far_longer_than_the_duration_keeps_both_ends():
    result = planner.plan({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "sample_period": 1e9})
    assert result["samples"]["time"] == [0.0, 1.0] and result["samples"]["position"] == [[0.0], [1.0]]
