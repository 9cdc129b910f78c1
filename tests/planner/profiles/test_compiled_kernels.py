"""The compiled kernels of planner.profiles.fast on their own: the cruise velocity of a stretched rest-to-rest double-S
against its defining equation and numpy's cubic roots, the binding-phase rule against a plain reference (its cap
included), the refusals that hand a request to the general path, and the derivative bound that spares the derivative
table. (test_fast_path holds the whole fast path equal to the general one.)"""

import math

import numpy as np
import pytest

from planner import analysis
from planner.errors import SolverFailure
from planner.profiles import MAX_BINDING_PHASES, fast
from planner.profiles.synchronization import JointPhases, binding_phases
from planner.trajectory import PiecewisePolynomial


def test_cruise_velocity_below_full_acceleration_solves_its_equation():
    """2 sqrt(vc/J) + height/vc = duration (no constant-acceleration phase): the constructed vc back to 1e-12, and the
    smaller positive root of x^3 - (T sqrt(J)/2) x^2 + h sqrt(J)/2 (x = sqrt(vc)) from numpy.roots."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        A, J = 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-1, 4)
        vc = rng.uniform(0.01, 0.99) * A * A / J  # below A^2/J: the jerk phases alone reach it
        height = 2.0 * vc * math.sqrt(vc / J) * 10 ** rng.uniform(0.01, 3)  # the two changes cover 2 vc sqrt(vc/J)
        duration = 2.0 * math.sqrt(vc / J) + height / vc
        found = fast.cruise_velocity_below_full_acceleration(height, A, J, duration)
        assert found == pytest.approx(vc, rel=1e-11)
        roots = np.roots([1.0, -duration * math.sqrt(J) / 2.0, 0.0, height * math.sqrt(J) / 2.0])
        smaller = min(r.real for r in roots if abs(r.imag) < 1e-9 * abs(r) and r.real > 0)
        assert found == pytest.approx(smaller**2, rel=1e-9)


def reference_binding(breaks, rows, limits, share):
    """The rule in plain Python: per joint, phases of non-zero length whose constant (jerk, else acceleration, else
    velocity) reaches share x its limit; neighbours binding the same quantity merged; concatenated, then cut."""
    found = []
    for j in range(rows.shape[0]):
        last = {}
        for i in range(rows.shape[1]):
            a, b = breaks[j, i], breaks[j, i + 1]
            if not b > a:
                continue
            c = rows[j, i]
            quantity, value = (2, 6 * c[3]) if c[3] else (1, 2 * c[2]) if c[2] else (0, c[1])
            if not abs(value) >= limits[quantity, j] * share:
                continue
            if quantity in last and last[quantity][3] == a:
                last[quantity][3] = b
            else:
                last[quantity] = [j, quantity, a, b]
                found.append(last[quantity])
    return found[:MAX_BINDING_PHASES]


def test_binding_phases_match_the_plain_rule_and_its_cap():
    """Random joints of 7 phases (zero-length phases and values under their limits among them), 25 joints so the cap of
    MAX_BINDING_PHASES is reached: the same records, in joint then time order."""
    rng = np.random.default_rng(8)
    dof, phases = 25, 7
    for _ in range(20):
        durations = rng.choice([0.0, 0.1, 0.5], (dof, phases))
        breaks = np.concatenate([np.zeros((dof, 1)), np.cumsum(durations, axis=1)], axis=1)
        limits = np.array([[2.0] * dof, [3.0] * dof, [5.0] * dof])
        rows = np.zeros((dof, phases, 4))
        kind = rng.integers(0, 3, (dof, phases))  # 0 cruise, 1 constant acceleration, 2 jerk
        at_limit = rng.random((dof, phases)) < 0.6
        for j in range(dof):
            for i in range(phases):
                level = limits[kind[j, i], j] * (1.0 if at_limit[j, i] else 0.5) * rng.choice([-1, 1])
                rows[j, i, 1 + kind[j, i]] = level / (1.0, 2.0, 6.0)[kind[j, i]]
        joints, quantities, starts, ends = fast.binding_phases(breaks, rows, limits)
        got = [[int(j), int(q), a, b] for j, q, a, b in zip(joints, quantities, starts, ends)]
        assert got == reference_binding(breaks, rows, limits, fast.SHARE)
        assert len(got) <= MAX_BINDING_PHASES


def test_binding_phases_of_joints_with_different_phase_counts():
    """The general path pads the joints to one table: a 3-phase trapezoid (ramp, coast, ramp at the limits) beside a
    1-phase joint whose acceleration is under its limit binds only the first joint's three phases."""
    trapezoid = JointPhases(np.array([0.0, 1.0, 3.0, 4.0]), np.array([[0.0, 0.0, 1.0], [1.0, 2.0, 0.0], [5.0, 2.0, -1.0]]))
    slow = JointPhases(np.array([0.0, 4.0]), np.array([[0.0, 0.0, 0.25]]))
    phases = binding_phases([trapezoid, slow], {"velocity": np.array([2.0, 2.0]), "acceleration": np.array([2.0, 2.0])})
    assert [(p["joint"], p["quantity"], p["start_time"], p["end_time"]) for p in phases] == [
        (0, "acceleration", 0.0, 1.0),
        (0, "velocity", 1.0, 3.0),
        (0, "acceleration", 3.0, 4.0),
    ]


@pytest.mark.parametrize(
    "q0, q1, limits",
    [
        ([0.0, 1.0], [1.0, 1.0], [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]),  # a joint that does not move
        ([0.0], [1.0], [[1.0], [0.0], [1.0]]),  # a zero limit
        ([0.0], [1.0], [[1.0], [1.0], [math.inf]]),  # an infinite limit
        ([0.0], [math.nan], [[1.0], [1.0], [1.0]]),  # a NaN position
        ([0.0], [1e308], [[1e-300], [1.0], [1.0]]),  # a motion that overflows: durations beyond floating point
    ],
)
def test_rest_to_rest_hands_what_it_cannot_answer_to_the_general_path(q0, q1, limits):
    assert fast.rest_to_rest("double_s", 0.0, np.array(q0), np.array(q1), np.array(limits)) is None


def test_a_known_derivative_bound_spares_the_derivative_table():
    """check_derivatives trusts a builder's finite bound (no table built) and checks the table itself otherwise."""
    bounded = PiecewisePolynomial([0.0, 1.0], np.ones((1, 1, 4)))
    bounded.derivative_bound = 6.0
    analysis.check_derivatives(bounded)
    assert bounded._stack is None
    overflowing = PiecewisePolynomial([0.0, 1e-300], np.full((1, 1, 4), 1e300))
    overflowing.derivative_bound = math.inf  # no bound known: the table decides
    with np.errstate(over="ignore", invalid="ignore"), pytest.raises(SolverFailure):
        analysis.check_derivatives(overflowing)


def test_without_a_writable_cache_the_kernels_compile_in_process(monkeypatch):
    """Where numba finds no writable cache location (numba's own cache=True would raise at import), `compiled` still
    gives a working kernel, compiled in the process."""
    from numba.core import caching

    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])

    def twice(x):
        return 2.0 * x

    kernel = fast.compiled(twice)
    assert kernel(1.5) == 3.0
    assert kernel._cache.__class__.__name__ == "NullCache"  # not cached on disk
