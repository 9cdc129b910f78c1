"""The three solve paths of planner.qp (dense LU, the full coefficient system as a band or through SuperLU,
and the knot-state form of splines through their knots) forced one at a time: against each other, against
scipy (CubicSpline, make_interp_spline) and an independent dense solve, with continuity at the breaks,
singular systems, and intervals spanning three orders of magnitude."""
import numpy as np
import pytest
from scipy.interpolate import CubicSpline, PPoly, make_interp_spline

import planner
from planner import qp
from planner.families import SOLVERS
from planner.qp import CoefficientSpace
from tests.references import cubic_spline_case, random_times

PATHS = {  # module constants that force each path, and the backends it may report
    "dense": ({"DENSE_LIMIT": 10**9, "KNOT_STATES": False}, ("dense-lu",)),
    "coefficients": ({"DENSE_LIMIT": 0, "KNOT_STATES": False}, ("banded-lu", "sparse-lu")),
    "knot-states": ({"DENSE_LIMIT": 0, "KNOT_STATES": True}, ("knot-states-banded-lu", "knot-states-sparse-lu")),
}
FREE_FIELDS = ("start_velocity", "end_velocity", "start_acceleration", "end_acceleration")

worst: dict[str, float] = {}


def record(name, error):
    worst[name] = max(worst.get(name, 0.0), float(error))
    return error


def relative_error(a, b):
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


def solve_on(monkeypatch, path, body):
    """The family's trajectory with the given path forced; checks that path was taken."""
    constants, backends = PATHS[path]
    for name, value in constants.items():
        monkeypatch.setattr(qp, name, value)
    trajectory, info = SOLVERS[body["method"]](planner.parse_problem(body))
    assert info["backend"].split("+")[0] in backends, info["backend"]
    return trajectory


def inside(times, count=1999):
    """Sample instants strictly inside the segments (a derivative that jumps at a break is compared on one side)."""
    t = np.linspace(times[0], times[-1], count)
    return t[~np.isin(t, times)]


def as_ppoly(trajectory):
    """The trajectory as a scipy PPoly (local time, descending), from its breaks and normalized coefficients."""
    c = trajectory.coefficients
    h = np.diff(trajectory.breaks)
    local = c / h[:, None, None] ** np.arange(c.shape[2])
    return PPoly(local.transpose(2, 0, 1)[::-1], trajectory.breaks)


def against(trajectory, reference, t, orders, name):
    """Worst relative error over the derivative orders, each relative to its own largest magnitude."""
    ours = as_ppoly(trajectory)
    return max(record(name, relative_error(ours(t, r), reference(t, r))) for r in orders)


def continuity_error(trajectory, orders):
    """Largest jump of the t-derivatives 0..orders-1 across the interior breaks, relative to each one's size."""
    c = trajectory.coefficients  # (m, dof, n) in tau
    h = np.diff(trajectory.breaks)[:, None]
    k = np.arange(c.shape[2])
    worst = 0.0
    for r in range(orders):
        falling = np.array([np.prod(np.arange(i - r + 1, i + 1)) if i >= r else 0.0 for i in k])
        end = (c * falling).sum(axis=2) / h**r  # tau = 1 of every segment
        start = c[:, :, r] * falling[r] / h**r  # tau = 0
        worst = max(worst, np.abs(end[:-1] - start[1:]).max() / max(1.0, np.abs(start).max(), np.abs(end).max()))
    return float(worst)


def knot_positions(trajectory):
    c = trajectory.coefficients
    return np.concatenate([c[:, :, 0], c[-1:, :, :].sum(axis=2)])


# ----- cubic splines: every path against scipy -----


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("boundary", ["clamped", "natural", "periodic"])
@pytest.mark.parametrize("seed", range(3))
def test_cubic_spline_against_scipy(monkeypatch, path, boundary, seed):
    rng = np.random.default_rng(10 * seed + len(boundary))
    n, dof = (60, 150, 400)[seed], int(rng.integers(1, 5))  # 4(n-1) unknowns: above the dense limit
    times = random_times(rng, n)
    body, reference = cubic_spline_case(rng, times, dof, boundary)
    trajectory = solve_on(monkeypatch, path, body)
    assert against(trajectory, reference, inside(times), range(4), f"cubic_spline/{boundary}/{path} vs scipy") < 1e-9
    assert record(f"continuity/cubic_spline/{path}", continuity_error(trajectory, 3)) < 1e-9
    positions = np.array(body["positions"])
    np.testing.assert_allclose(knot_positions(trajectory), positions, rtol=0, atol=1e-12 * np.abs(positions).max())


@pytest.mark.parametrize("boundary", ["clamped", "natural", "periodic"])
def test_large_cubic_spline_takes_the_knot_state_path(boundary):
    rng = np.random.default_rng(7)
    n, dof = 5000, 3
    times = random_times(rng, n)
    positions = rng.uniform(-3, 3, (n, dof))
    bc = {"clamped": ((1, np.zeros(dof)), (1, np.zeros(dof))), "natural": "natural", "periodic": "periodic"}[boundary]
    if boundary == "periodic":
        positions[-1] = positions[0]
    trajectory, info = SOLVERS["cubic_spline"](
        planner.parse_problem({"method": "cubic_spline", "times": times.tolist(), "positions": positions.tolist(), "boundary": boundary})
    )
    assert info["backend"] == ("knot-states-sparse-lu" if boundary == "periodic" else "knot-states-banded-lu")
    spline = CubicSpline(times, positions, bc_type=bc)
    reference = PPoly(spline.c, spline.x)
    assert against(trajectory, reference, inside(times, 20001), range(4), f"cubic_spline/{boundary}/5000 knots vs scipy") < 1e-9


def test_small_problems_take_the_dense_path():
    for body in ({"method": "cubic_spline", "times": [1, 2, 2.5, 4], "positions": [45, 90, -45, 45]},
                 {"method": "four_three_four", "times": [0, 2, 4, 6], "positions": [0, 10, 80, 90]},
                 {"method": "quintic", "times": [0, 3], "start": {"position": [1, 2]}, "goal": {"position": [3, 4]}}):
        assert SOLVERS[body["method"]](planner.parse_problem(body))[1]["backend"] == "dense-lu"


# ----- via points: free boundary values, against scipy and between paths -----


def via_body(rng, n, degree, given, dof=3, span=1.5, **extra):
    """A via_points body: the boundary fields in `given` get random values, the others are null (free)."""
    times = random_times(rng, n, span)
    body = {"method": "via_points", "degree": degree, "times": times.tolist(), "positions": rng.uniform(-10, 10, (n, dof)).tolist(), **extra}
    for field in FREE_FIELDS:
        body[field] = rng.uniform(-5, 5, dof).tolist() if field in given else None
    return body


def end_conditions(body, end, cost_order):
    """The minimizer's boundary conditions at one end: each given value, and for each free derivative s the
    natural condition d^(2 cost_order - 1 - s) q / dt = 0 (from the boundary terms of the first variation).
    Degree 3 has one condition per end here: the given acceleration, else the given velocity, else natural."""
    velocity, acceleration = body[f"{end}_velocity"], body[f"{end}_acceleration"]
    zero = np.zeros(len(body["positions"][0]))
    if body["degree"] == 3:
        if acceleration is not None:
            return [(2, np.array(acceleration))]
        return [(1, np.array(velocity)) if velocity is not None else (2 * cost_order - 2, zero)]
    return [(1, np.array(velocity)) if velocity is not None else (2 * cost_order - 2, zero),
            (2, np.array(acceleration)) if acceleration is not None else (2 * cost_order - 3, zero)]


CASES_3 = [("start_velocity", "end_velocity"), ("end_velocity",), (), ("start_acceleration", "end_velocity")]
CASES_5 = [FREE_FIELDS, ("start_velocity", "end_acceleration"), (), ("start_acceleration",), ("end_velocity", "end_acceleration")]


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("degree, given", [(3, g) for g in CASES_3] + [(5, g) for g in CASES_5])
def test_via_points_against_scipy(monkeypatch, path, degree, given):
    """Degree 3 minimizing acceleration: a cubic spline whose free ends are natural (q'' = 0). Degree 5
    minimizing jerk: the C4 quintic spline whose free ends have q'''' = 0 (velocity) or q''' = 0
    (acceleration), from scipy's make_interp_spline."""
    rng = np.random.default_rng(degree * 100 + len(given))
    n = 60 if degree == 3 else 45
    body = via_body(rng, n, degree, given)
    cost = 2 if degree == 3 else 3
    times, positions = np.array(body["times"]), np.array(body["positions"])
    left, right = end_conditions(body, "start", cost), end_conditions(body, "end", cost)
    if degree == 3:
        reference = CubicSpline(times, positions, bc_type=(left[0], right[0]))
    else:
        reference = make_interp_spline(times, positions, k=5, bc_type=(left, right))
    trajectory = solve_on(monkeypatch, path, body)
    tolerance = 1e-9 if degree == 3 else 1e-8  # the quintic B-spline reference itself is good to ~1e-10 here
    assert against(trajectory, reference, inside(times), range(degree + 1), f"via_points/{degree}/{path} vs scipy") < tolerance
    assert record(f"continuity/via_points/{degree}/{path}", continuity_error(trajectory, degree)) < 1e-9


def dense_kkt(body, cost_order):
    """Independent reference: the equality-constrained QP in normalized coefficients, built row by row and
    solved as one dense KKT system [[2H, A^T], [A, 0]] (positions, continuity, given boundary values)."""
    times, q = np.array(body["times"]), np.array(body["positions"])
    degree, (n, dof) = body["degree"], q.shape
    m, w = n - 1, degree + 1
    h = np.diff(times)
    k = np.arange(w)

    def weights(order, tau):  # d^order/dtau^order of tau^k
        f = np.array([np.prod(np.arange(i - order + 1, i + 1)) if i >= order else 0.0 for i in k])
        return f * (1.0 if tau else (k == order))

    rows, rhs = [], []
    for i in range(m):
        for tau, value in ((0, q[i]), (1, q[i + 1])):
            row = np.zeros(m * w)
            row[i * w : (i + 1) * w] = weights(0, tau)
            rows.append(row), rhs.append(value)
    for i in range(m - 1):
        for r in range(1, degree):
            g = min(h[i], h[i + 1])
            row = np.zeros(m * w)
            row[i * w : (i + 1) * w] = weights(r, 1) * (g / h[i]) ** r
            row[(i + 1) * w : (i + 2) * w] = -weights(r, 0) * (g / h[i + 1]) ** r
            rows.append(row), rhs.append(np.zeros(dof))
    for field, (i, tau, r) in zip(FREE_FIELDS, ((0, 0, 1), (m - 1, 1, 1), (0, 0, 2), (m - 1, 1, 2))):
        if body[field] is not None:
            row = np.zeros(m * w)
            row[i * w : (i + 1) * w] = weights(r, tau)
            rows.append(row), rhs.append(np.array(body[field]) * h[i] ** r)
    a, b = np.array(rows), np.array(rhs)
    f = np.array([np.prod(np.arange(i - cost_order + 1, i + 1)) if i >= cost_order else 0.0 for i in k])
    power = np.maximum(k[:, None] + k[None, :] - 2 * cost_order + 1, 1)
    gram = np.where((k[:, None] >= cost_order) & (k[None, :] >= cost_order), np.outer(f, f) / power, 0.0)
    cost = np.zeros((m * w, m * w))
    for i in range(m):
        cost[i * w : (i + 1) * w, i * w : (i + 1) * w] = gram * h[i] ** (1 - 2 * cost_order)
    kkt = np.block([[2 * cost, a.T], [a, np.zeros((a.shape[0], a.shape[0]))]])
    x = np.linalg.solve(kkt, np.concatenate([np.zeros((m * w, dof)), b]))[: m * w]
    return x.reshape(m, w, dof).transpose(0, 2, 1)


@pytest.mark.parametrize("minimize, degree, given", [
    ("snap", 5, FREE_FIELDS[:1]), ("acceleration", 5, ()), ("snap", 5, ("end_velocity", "end_acceleration")),
    ("jerk", 3, ("end_velocity",)), ("jerk", 3, ()),
])
def test_via_points_paths_agree_with_a_dense_kkt(monkeypatch, minimize, degree, given):
    """Costs without a closed-form reference: every path against one dense KKT solve (intervals spanning
    one order of magnitude, where the reduced problems are well conditioned)."""
    rng = np.random.default_rng(len(given) * 10 + degree)
    body = via_body(rng, 32 if degree == 5 else 45, degree, given, span=0.5, minimize=minimize)
    reference = dense_kkt(body, {"acceleration": 2, "jerk": 3, "snap": 4}[minimize])
    for path in PATHS:
        trajectory = solve_on(monkeypatch, path, body)
        error = relative_error(trajectory.coefficients, reference)
        assert record(f"via_points/{degree}/{minimize}/{path} vs dense KKT", error) < 1e-9, path


@pytest.mark.parametrize("degree", [3, 5])
def test_knot_states_match_the_coefficient_system(monkeypatch, degree):
    """The two factorizations of the same QP, at 300 knots with intervals spanning three orders of magnitude."""
    rng = np.random.default_rng(degree)
    body = via_body(rng, 300, degree, ("start_velocity", "end_velocity") if degree == 3 else FREE_FIELDS[1:3], dof=4)
    a = solve_on(monkeypatch, "knot-states", body)
    b = solve_on(monkeypatch, "coefficients", body)
    assert record(f"via_points/{degree}/knot-states vs coefficients", relative_error(a.coefficients, b.coefficients)) < 1e-9


@pytest.mark.parametrize("n", [2, 3, 4])
def test_fewest_knots_on_every_path(monkeypatch, n):
    """One to three segments (an empty continuity block, a periodic wrap onto the same segment)."""
    rng = np.random.default_rng(n)
    bodies = [{"method": "cubic_spline", "boundary": boundary} for boundary in ("clamped", "natural", "periodic")]
    bodies += [{"method": "via_points", "degree": degree, "start_velocity": None, "end_acceleration": None} for degree in (3, 5)]
    for body in bodies:
        positions = rng.uniform(-1, 1, (n, 2))
        if body.get("boundary") == "periodic":
            positions[-1] = positions[0]
        body.update(times=np.cumsum(rng.uniform(0.1, 2, n)).tolist(), positions=positions.tolist())
        reference = solve_on(monkeypatch, "dense", body).coefficients
        for path in ("coefficients", "knot-states"):
            error = relative_error(solve_on(monkeypatch, path, body).coefficients, reference)
            assert record(f"fewest knots/{path} vs dense", error) < 1e-12, (body, path)


def test_four_three_four_dense_plan_matches_the_sparse_path(monkeypatch):
    """Mixed degrees: the dense plan's padded unknowns against the full system's banded solve."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        body = {"method": "four_three_four", "times": np.cumsum(10 ** rng.uniform(-1.5, 1.5, 4)).tolist(),
                "positions": rng.uniform(-90, 90, (4, 2)).tolist(), "start_velocity": [1.0, -2.0], "end_acceleration": 3.0}
        a = solve_on(monkeypatch, "dense", body)
        b = solve_on(monkeypatch, "coefficients", body)
        assert record("four_three_four/dense vs coefficients", relative_error(a.coefficients, b.coefficients)) < 1e-12
        assert a.degrees.tolist() == b.degrees.tolist() == [4, 3, 4]
        assert np.all(a.coefficients[1, :, 4] == 0)


def test_limit_qp_on_the_knot_state_basis(monkeypatch):
    """solve_with_limits takes X0 and N from either basis: the same QP, the same answer, within the limits."""
    rng = np.random.default_rng(11)
    body = via_body(rng, 50, 3, ("start_velocity",), dof=2, span=0.3)
    body.update(enforce_limits=True, limits={"velocity": 40.0})
    a = solve_on(monkeypatch, "knot-states", body)
    b = solve_on(monkeypatch, "coefficients", body)
    assert relative_error(a.coefficients, b.coefficients) < 1e-6
    assert np.abs(a.peaks([1])[0]).max() <= 40.0 * (1 + 1e-9)


# ----- the explicit API and singular systems -----


def explicit_rows(times, positions, degree):
    """A spline through its knots written with condition/match instead of through_knots (no knot-state path)."""
    m = len(times) - 1
    space = CoefficientSpace(times, degree, positions.shape[1])
    segments = np.arange(m)
    space.condition(segments, 0, 0, positions[:-1])
    space.condition(segments, 1, 0, positions[1:])
    for order in range(1, degree):
        space.match(segments[:-1], 1, segments[1:], 0, order)
    return space


@pytest.mark.parametrize("path", list(PATHS))
def test_through_knots_records_the_same_rows(monkeypatch, path):
    rng = np.random.default_rng(5)
    times, positions = random_times(rng, 80), rng.uniform(-1, 1, (80, 2))
    v0, v1 = np.array([1.0, -1.0]), np.array([0.5, 2.0])
    explicit = explicit_rows(times, positions, 3)
    marked = CoefficientSpace(times, 3, 2)
    marked.through_knots(positions, continuity=2)
    for space in (explicit, marked):
        space.condition(0, 0, 1, v0)
        space.condition(len(times) - 2, 1, 1, v1)
    for name, value in PATHS[path][0].items():
        monkeypatch.setattr(qp, name, value)
    a, _ = explicit.solve(2)
    b, info = marked.solve(2)
    assert info["backend"] in PATHS[path][1]
    assert relative_error(a.coefficients, b.coefficients) < 1e-12
    np.testing.assert_array_equal(explicit._assemble()[3], marked._assemble()[3])  # the same full system


@pytest.mark.parametrize("path", list(PATHS))
def test_singular_conditions_fail_in_every_path(monkeypatch, path):
    """The start velocity twice and no end condition: square but singular."""
    for name, value in PATHS[path][0].items():
        monkeypatch.setattr(qp, name, value)
    rng = np.random.default_rng(2)
    times, positions = random_times(rng, 60), rng.uniform(-1, 1, (60, 1))
    space = CoefficientSpace(times, 3, 1)
    space.through_knots(positions, continuity=2)
    space.condition(0, 0, 1, [1.0])
    space.condition(0, 0, 1, [1.0])
    with pytest.raises(planner.SolverFailure) as error:
        space.solve(2)
    assert error.value.message in (qp.SINGULAR, qp.NUMERICALLY_SINGULAR)


@pytest.mark.parametrize("path", list(PATHS))
def test_numerically_singular_conditions_fail_in_every_path(monkeypatch, path):
    """Degree 3 with both start values given and both end values free: an initial-value problem whose
    solution grows like (2 + sqrt 3)^m, numerically singular over 80 knots."""
    rng = np.random.default_rng(4)
    body = via_body(rng, 80, 3, ("start_velocity", "start_acceleration"), dof=1, span=0.3)
    for name, value in PATHS[path][0].items():
        monkeypatch.setattr(qp, name, value)
    with pytest.raises(planner.SolverFailure) as error:
        SOLVERS["via_points"](planner.parse_problem(body))
    assert error.value.message in (qp.SINGULAR, qp.NUMERICALLY_SINGULAR)


def test_report_worst_errors(capsys):
    """Prints the worst relative errors measured above (pytest -s shows them); runs last in this module."""
    assert worst, "the tests above must have run"
    with capsys.disabled():
        for name, error in sorted(worst.items()):
            print(f"\nworst relative error {name}: {error:.2e}", end="")
