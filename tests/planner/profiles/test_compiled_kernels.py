"""The compiled kernels of planner.profiles.kernels on their own: the cruise velocity of a stretched rest-to-rest double-S
against its defining equation and numpy's cubic roots, the binding-phase rule against a plain reference (its cap
included), the general path's assembly against the numpy one it replaced (tests/planner/profiles/reference.py), the
refusals that hand a request to the general path, and the derivative bound that spares the derivative table. (test_fast_path holds the whole fast path equal to the general one.)"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planner import analysis
from planner.errors import SolverFailure
from planner.profiles import kernels
from planner.profiles.constants import MAX_BINDING_PHASES, SHARE
from planner.profiles.synchronization import JointPhases, assemble, binding_phases
from planner.trajectory import PiecewisePolynomial
from tests.planner.profiles import reference

REPOSITORY = Path(__file__).resolve().parents[3]


def test_cruise_velocity_below_full_acceleration_solves_its_equation():
    """2 sqrt(vc/J) + height/vc = duration (no constant-acceleration phase): the constructed vc back to 1e-12, and the
    smaller positive root of x^3 - (T sqrt(J)/2) x^2 + h sqrt(J)/2 (x = sqrt(vc)) from numpy.roots."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        A, J = 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-1, 4)
        vc = rng.uniform(0.01, 0.99) * A * A / J  # below A^2/J: the jerk phases alone reach it
        height = 2.0 * vc * math.sqrt(vc / J) * 10 ** rng.uniform(0.01, 3)  # the two changes cover 2 vc sqrt(vc/J)
        duration = 2.0 * math.sqrt(vc / J) + height / vc
        found = kernels.cruise_velocity_below_full_acceleration(height, A, J, duration)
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
        joints, quantities, starts, ends = kernels.binding_phases(breaks, rows, limits)
        got = [[int(j), int(q), a, b] for j, q, a, b in zip(joints, quantities, starts, ends)]
        assert got == reference_binding(breaks, rows, limits, SHARE)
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
    assert kernels.rest_to_rest(0.0, np.array(q0), np.array(q1), np.array(limits)) is None


def test_a_known_derivative_bound_spares_the_derivative_table():
    """check_derivatives trusts a builder's finite bound (no table built) and checks the table itself otherwise."""
    bounded = PiecewisePolynomial([0.0, 1.0], np.ones((1, 1, 4)))
    analysis.check_derivatives(bounded, 6.0)
    assert bounded._stack is None
    overflowing = PiecewisePolynomial([0.0, 1e-300], np.full((1, 1, 4), 1e300))
    with np.errstate(over="ignore", invalid="ignore"), pytest.raises(SolverFailure):
        analysis.check_derivatives(overflowing, math.inf)  # no bound known: the table decides


def test_without_a_writable_cache_the_kernels_compile_in_process(monkeypatch):
    """Where numba finds no writable cache location (numba's own cache=True would raise at import), `compiled` still
    gives a working kernel, compiled in the process."""
    from numba.core import caching

    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])

    def twice(x):
        return 2.0 * x

    kernel = kernels.compiled(twice)
    assert kernel(1.5) == 3.0
    assert kernel._cache.__class__.__name__ == "NullCache"  # not cached on disk


KERNELS_CALLING_KERNELS = """
@compiled
def doubled(x):
    return 2.0 * x


@compiled
def doubled_plus_one(x):
    return doubled(x) + 1.0
"""


def test_a_kernel_is_compiled_on_its_first_call_and_then_called_as_numba_s_own():
    """planner.compiled defers numba to a kernel's first call; a kernel calling a kernel compiles (numba sees a dispatcher
    in its globals), and after that call the module's names are the numba dispatchers themselves, not the placeholders."""
    from numba.core.registry import CPUDispatcher

    from planner.compiled import Kernel, compiled

    namespace = {"compiled": compiled}
    exec(KERNELS_CALLING_KERNELS, namespace)  # no source file: numba cannot cache these, so the in-process fallback compiles them
    assert isinstance(namespace["doubled_plus_one"], Kernel) and namespace["doubled_plus_one"].dispatcher is None
    assert namespace["doubled_plus_one"](1.5) == 4.0
    assert isinstance(namespace["doubled"], CPUDispatcher) and isinstance(namespace["doubled_plus_one"], CPUDispatcher)
    assert namespace["doubled"](0.25) == 0.5 and namespace["doubled_plus_one"].signatures  # compiled for (float64,)


def test_importing_planner_loads_neither_numba_nor_scipy_optimize_nor_scipy_sparse():
    """Those imports (some 0.5 s of CPU) wait for the paths that use them; planner.warm_up loads the kernels, after which
    every planner module names numba dispatchers only. A fresh interpreter: this one has loaded them all."""
    script = (
        "import sys\n"
        "import planner\n"
        "from planner.compiled import Kernel\n"
        "print(sorted(m for m in ('numba', 'scipy.optimize', 'scipy.sparse') if m in sys.modules))\n"
        "planner.warm_up()\n"
        "print('numba' in sys.modules, sorted(f'{n}.{k}' for n, m in list(sys.modules.items()) if n.startswith('planner')"
        " for k, v in vars(m).items() if isinstance(v, Kernel)))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=REPOSITORY, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[-2:] == ["[]", "True []"], done.stdout


def random_joints(rng, dof, width):
    """Joints of different phase counts on one [start, end]: phase lengths among them zero and below MERGE of the duration
    (merged), random local coefficients (some powers zero: lower piece degrees)."""
    start = float(rng.uniform(-1.0, 3.0))
    lengths = [rng.choice([0.0, 1e-15, 0.1, 0.37, 1.0], int(rng.integers(1, 8))) for _ in range(dof)]
    total = max(float(np.sum(x)) for x in lengths) or 1.0
    joints = []
    for x in lengths:
        breaks = start + np.concatenate([[0.0], np.cumsum(x)])
        breaks[-1] = start + total  # every joint ends at the common end (the last phase takes the rest)
        coefficients = rng.normal(size=(x.size, width)) * (rng.random((x.size, width)) < 0.8)
        joints.append(JointPhases(breaks, coefficients))
    return joints


def test_the_general_assembly_is_the_numpy_reference_bit_for_bit():
    """synchronization.assemble (kernels.shift_to_pieces, then the normalization) against the pure-numpy assembly it
    replaced (tests/planner/profiles/reference.py) on random joints: the same breaks, coefficients and degrees, exactly."""
    rng = np.random.default_rng(21)
    for _ in range(300):
        width = int(rng.choice([3, 4]))
        joints = random_joints(rng, int(rng.integers(1, 8)), width)
        ours, expected = assemble(joints, width), reference.assemble(joints, width)
        assert ours.breaks.tolist() == expected.breaks.tolist()
        assert ours.coefficients.tolist() == expected.coefficients.tolist()
        assert ours.degrees.tolist() == expected.degrees.tolist()


def change_time(delta, A, J):
    """T(delta): the minimal time of a velocity change delta >= 0 from and to zero acceleration (double_s' module docstring)."""
    return delta / A + A / J if delta * J >= A * A else 2.0 * math.sqrt(delta / J)


def test_rest_to_rest_closed_forms_solve_their_equations():
    """The peak velocity without a cruise covers the height, D(vp) = vp T(vp) = height (below V), and the stretched cruise
    velocity takes the duration, 2 T(vc) + (height - vc T(vc)) / vc = duration; both sides of A^2/J drawn."""
    rng = np.random.default_rng(12)
    for _ in range(400):
        A, J = 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(0, 3)
        full = A * A / J
        peak = full * 10 ** rng.uniform(-1.5, 1.5)  # a triangular or a trapezoidal acceleration
        height = peak * change_time(peak, A, J)
        found = kernels.rest_to_rest_peak_velocity(height, 2.0 * peak, A, J)
        assert found == pytest.approx(peak, rel=1e-12)
        assert kernels.rest_to_rest_peak_velocity(height, 0.5 * peak, A, J) == 0.5 * peak  # capped at V
        cruise_velocity = peak * rng.uniform(0.05, 0.95)
        duration = 2.0 * change_time(cruise_velocity, A, J) + (height - cruise_velocity * change_time(cruise_velocity, A, J)) / cruise_velocity
        assert kernels.rest_to_rest_cruise_velocity(height, A, J, duration) == pytest.approx(cruise_velocity, rel=1e-9)
