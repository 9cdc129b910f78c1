"""The trajectory type: evaluation against scipy PPoly, exact peaks against dense sampling, continuity."""

import numpy as np
import pytest
from scipy.interpolate import PPoly

import planner
from planner.trajectory import PiecewisePolynomial, TimeOutOfRange, unit_interval_roots


def random_trajectory(rng, m=6, dof=3, degree=5):
    breaks = np.cumsum(np.concatenate([[rng.uniform(-1, 1)], 10 ** rng.uniform(-1, 1, m)]))
    return PiecewisePolynomial(breaks, rng.normal(size=(m, dof, degree + 1)) * 10)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("segments", [6, 60])  # 108 / 1080 coefficients: the derivative table by one gather / by steps
def test_evaluation_matches_ppoly(seed, segments):
    rng = np.random.default_rng(seed)
    trajectory = random_trajectory(rng, m=segments)
    assert (trajectory.coefficients.size <= 512) == (segments == 6)
    t = np.linspace(trajectory.start_time, trajectory.end_time, 777)
    reference = trajectory.to_ppoly()  # scipy's own evaluation (and differentiation) of the same function
    assert isinstance(reference, PPoly) and reference.c.shape == (6, segments, 3)
    for derivative in range(4):
        expected = reference(t, derivative)
        for joint in range(trajectory.dof):
            np.testing.assert_allclose(
                trajectory(t, derivative)[:, joint], expected[:, joint], rtol=1e-9, atol=1e-9 * np.abs(expected[:, joint]).max()
            )


def one_sided_values(trajectory, t, derivative):
    """Values at t from every segment whose closed interval holds t (both sides at a break): list of (dof,)."""
    d = trajectory.derivative_coefficients(derivative)
    out = []
    for i in range(trajectory.segment_count):
        if trajectory.breaks[i] <= t <= trajectory.breaks[i + 1]:
            tau = (t - trajectory.breaks[i]) / trajectory.intervals[i]
            out.append(np.polynomial.polynomial.polyval(tau, d[i].T))
    return out


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("degree", [3, 4, 5])
def test_exact_peaks_bound_dense_samples(seed, degree):
    rng = np.random.default_rng(1000 + seed)
    trajectory = random_trajectory(rng, m=int(rng.integers(1, 8)), dof=int(rng.integers(1, 4)), degree=degree)
    # 2001 samples inside every segment, each segment evaluated on its own closed interval
    tau = np.linspace(0, 1, 2001)
    for derivative in (1, 2, 3):
        value, at = trajectory.peak(derivative)
        d = trajectory.derivative_coefficients(derivative)
        dense = np.abs(np.polynomial.polynomial.polyval(tau, d.reshape(-1, d.shape[2]).T).reshape(d.shape[0], d.shape[1], -1)).max(axis=(0, 2))
        assert np.all(np.abs(value) >= dense * (1 - 1e-12))
        assert np.all(np.abs(value) <= dense * (1 + 1e-5))
        for j in range(trajectory.dof):  # the reported instant carries the reported value (on one side of a break)
            sides = one_sided_values(trajectory, at[j], derivative)
            assert min(abs(side[j] - value[j]) for side in sides) <= 1e-9 * abs(value[j]) + 1e-12


def test_roots_against_numpy():
    rng = np.random.default_rng(7)
    polys = rng.normal(size=(400, 5))
    polys[:50, 4] = 0  # lower effective degree
    polys[50:80, 3:] = 0
    found = unit_interval_roots(polys)
    for row, roots in zip(polys, found):
        trimmed = np.trim_zeros(row, "b")
        reference = np.roots(trimmed[::-1]) if trimmed.size > 1 else np.array([])
        reference = np.sort(reference[(np.abs(reference.imag) < 1e-9) & (reference.real >= 0) & (reference.real <= 1)].real)
        np.testing.assert_allclose(np.sort(roots[~np.isnan(roots)]), reference, atol=1e-9)


def test_bases_are_the_same_function():
    rng = np.random.default_rng(3)
    trajectory = random_trajectory(rng, m=4, dof=2, degree=4)
    t = np.linspace(trajectory.start_time, trajectory.end_time, 301)
    index = np.clip(np.searchsorted(trajectory.breaks, t, side="right") - 1, 0, 3)
    local = trajectory.coefficients_in("local")
    absolute = trajectory.coefficients_in("absolute")
    for j in range(2):
        from_local = [np.polynomial.polynomial.polyval(ti - trajectory.breaks[i], local[i, j]) for ti, i in zip(t, index)]
        from_absolute = [np.polynomial.polynomial.polyval(ti, absolute[i, j]) for ti, i in zip(t, index)]
        np.testing.assert_allclose(from_local, trajectory(t)[:, j], rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(from_absolute, trajectory(t)[:, j], rtol=1e-9, atol=1e-8)


def test_scale_time_divides_derivatives():
    rng = np.random.default_rng(4)
    trajectory = random_trajectory(rng, m=3, dof=2)
    scaled = trajectory.scale_time(2.5)
    assert scaled.duration == pytest.approx(2.5 * trajectory.duration)
    t = np.linspace(trajectory.start_time, trajectory.end_time, 101)
    t_scaled = trajectory.start_time + 2.5 * (t - trajectory.start_time)
    for r in range(4):
        np.testing.assert_allclose(scaled(t_scaled, r), trajectory(t, r) / 2.5**r, rtol=1e-10, atol=1e-10)


def test_no_silent_extrapolation():
    trajectory = random_trajectory(np.random.default_rng(5), m=2)
    with pytest.raises(TimeOutOfRange, match="no extrapolation") as raised:
        trajectory(np.array([trajectory.end_time + 1.0]))
    assert isinstance(raised.value, ValueError)
    assert (raised.value.time, raised.value.start, raised.value.end) == (trajectory.end_time + 1.0, trajectory.start_time, trajectory.end_time)


@pytest.mark.parametrize(
    "body, continuity",
    [
        ({"method": "cubic_spline", "times": [0, 0.01, 1, 10.5, 11], "positions": [[0, 1], [3, -2], [1, 5], [7, 7], [0, 1]]}, 2),
        ({"method": "cubic_spline", "boundary": "periodic", "times": [0, 1, 3, 3.5], "positions": [5, -1, 2, 5]}, 2),
        ({"method": "four_three_four", "times": [0, 0.5, 4, 4.2], "positions": [[0, 5], [2, 5], [80, 7], [90, 5]]}, 2),
        ({"method": "via_points", "degree": 5, "times": [0, 1, 1.5, 4, 9], "positions": [0, 3, -1, 8, 2]}, 4),
        ({"method": "via_points", "degree": 3, "times": [0, 1, 1.5, 4, 9], "positions": [0, 3, -1, 8, 2]}, 2),
    ],
)
def test_continuity_and_interpolation(body, continuity):
    problem = planner.parse_problem(body)
    trajectory = planner.solve(problem).trajectory
    np.testing.assert_allclose(trajectory.knot_values(0), problem.knot_positions, atol=1e-9)
    for order in range(continuity + 1):
        d = trajectory.derivative_coefficients(order)
        left = d[:-1].sum(axis=2)  # tau = 1 of segment i
        right = d[1:, :, 0]  # tau = 0 of segment i + 1
        scale = max(1.0, np.abs(d).max())
        np.testing.assert_allclose(left, right, atol=1e-9 * scale, err_msg=f"order {order}")
    if body.get("boundary") == "periodic":
        for order in (1, 2):
            values = trajectory.knot_values(order)
            np.testing.assert_allclose(values[0], values[-1], atol=1e-9 * np.abs(values).max())


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_vectorized_peaks_match_a_per_segment_numpy_roots_reference(degree):
    """All segments and joints at once (closed-form roots) against one segment and joint at a time with
    numpy.roots (companion eigenvalues) on the exact derivative."""
    trajectory = random_trajectory(np.random.default_rng(11 + degree), m=40, dof=3, degree=degree)
    value, at = trajectory.peaks((1, 2, 3))
    for i, r in enumerate((1, 2, 3)):
        d = trajectory.derivative_coefficients(r)
        best = np.zeros(trajectory.dof)
        for segment in range(trajectory.segment_count):
            for j in range(trajectory.dof):
                p = np.trim_zeros(d[segment, j], "b")
                dp = np.polynomial.polynomial.polyder(p) if p.size > 1 else np.zeros(1)
                roots = np.roots(dp[::-1]) if np.trim_zeros(dp, "b").size > 1 else np.array([])
                tau = np.concatenate([[0.0, 1.0], roots[(np.abs(roots.imag) < 1e-9) & (roots.real >= 0) & (roots.real <= 1)].real])
                best[j] = max(best[j], np.abs(np.polynomial.polynomial.polyval(tau, p)).max())
        np.testing.assert_allclose(np.abs(value[i]), best, rtol=1e-12)


@pytest.mark.parametrize(
    "roots, tolerance",
    [((0.1, 0.6, 0.7), 1e-12), ((0.25, 3.0, -2.0), 1e-12), ((0.3, 0.5, 0.5), 2e-5), ((0.2, 0.2 + 1e-9, 0.9), 2e-5), ((0.5, 0.5, 0.5), 2e-5)],
)
def test_cubic_closed_form_keeps_close_and_double_roots(roots, tolerance):
    """Large degree-3 batches use the closed form: simple roots to 1e-12; double, triple and clustered roots
    are not lost."""
    coefficients = np.repeat(np.polynomial.polynomial.polyfromroots(roots)[None, :] * 7.0, 64, axis=0)  # a closed-form batch
    found = unit_interval_roots(coefficients)[0]
    found = found[~np.isnan(found)]
    for r in roots:
        if 0 <= r <= 1:
            assert np.min(np.abs(found - r)) < tolerance


def test_large_trajectories_take_per_order_passes_with_the_same_answers():
    """Above 16384 coefficients the orders are searched one pass each instead of one padded pass: chunks
    small enough for the padded pass, combined, give the same peaks."""
    rng = np.random.default_rng(21)
    trajectory = random_trajectory(rng, m=1200, dof=3, degree=5)
    assert trajectory.coefficients.size > 16384
    value, at = trajectory.peaks((1, 2, 3))
    best = np.zeros((3, 3))
    for start in range(0, 1200, 300):
        chunk = PiecewisePolynomial(trajectory.breaks[start : start + 301], trajectory.coefficients[start : start + 300])
        assert chunk.coefficients.size <= 16384
        chunk_value, _ = chunk.peaks((1, 2, 3))
        best = np.maximum(best, np.abs(chunk_value))
    np.testing.assert_allclose(np.abs(value), best, rtol=1e-12)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal arrays, NaN where the other has NaN, and the same sign on every zero."""
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_peaks_and_samples_are_the_numpy_paths_bit_for_bit(seed):
    """A cubic's peaks (every next derivative linear), every trajectory's samples and knot states are compiled passes
    (planner.trajectory_kernels): they give the numpy paths' numbers to the bit, ties (flat segments, repeated values) and
    zeros of either sign included."""
    from planner.trajectory import _largest_candidates

    rng = np.random.default_rng(seed)
    compiled = 0
    for trial in range(150):
        m, dof, n = int(rng.integers(1, 9)), int(rng.integers(1, 5)), int(rng.integers(1, 8))
        coefficients = rng.normal(size=(m, dof, n)) * 10.0 ** float(rng.integers(-3, 4))
        if trial % 4 == 0:  # a lower degree than the padding, or a flat joint, or a motionless one: ties everywhere
            coefficients[:, :, int(rng.integers(1, n + 1)) :] = 0.0
        if trial % 5 == 0:
            coefficients[:, 0] = -0.0
        if trial % 9 == 0:
            coefficients[:] = np.round(coefficients)
        breaks = np.cumsum(rng.uniform(0.1, 2.0, m + 1)) - float(trial % 3)
        trajectory = PiecewisePolynomial(breaks, coefficients)
        for orders in ((1, 2, 3), (1,), (2, 3), (3,), (0,)):
            compiled += trajectory.coefficients.shape[2] - 3 <= min(orders) and max(orders) < trajectory.coefficients.shape[2]
            value, at = trajectory.peaks(orders)
            reference = _largest_candidates(*trajectory._candidates(orders), trajectory.breaks, trajectory.intervals)
            assert _same_bits(value, reference[0]) and _same_bits(at, reference[1]), (trial, orders)
        times = np.concatenate([breaks[:1], np.sort(rng.uniform(breaks[0], breaks[-1], 40)), breaks[1:]])  # the breaks too
        for orders in (1, 4, n + 2):
            assert _same_bits(trajectory.sample(times, orders), trajectory._evaluate(*trajectory._locate(times), orders))
            stack, used = trajectory._powers_first(), min(orders, n)  # the knot states: first powers, then the last segment's sum
            states = np.zeros((orders, m + 1, dof))
            states[:used, :-1] = stack[0, :used]
            stack[:, :used, -1].sum(axis=0, out=states[:used, -1])
            assert _same_bits(trajectory.knot_states(orders), states)
    assert compiled > 100  # the compiled peaks did run
    standstill = PiecewisePolynomial([1.0, 1.0], np.array([[[2.0, 0.0, 0.0, 0.0]]]))  # zero length: spans of 1
    assert _same_bits(standstill.sample(np.array([1.0]), 4), standstill._evaluate(*standstill._locate(np.array([1.0])), 4))
