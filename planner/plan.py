"""``solve(body) -> Plan``: a problem of any family solved, with its exact analysis.

parse (pydantic, typed errors: ``planner.validation``) -> family solve (coefficient-space QP, ``planner.families``)
-> ``Plan`` (trajectory, exact peaks, position extremes, knot states with the body's values exact, limit check,
uniform time scaling, then the stretch to whole sample periods of ``duration_rounding``). Its JSON is
``planner.contract.response(plan)`` (``planner.plan(body)`` and ``planner.solve_problem(problem)`` at the package's
face, which add the task space for a body with a robot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pydantic import BaseModel, TypeAdapter

from . import analysis
from .analysis import Binding, LimitsCheck, PositionRange, TimeScaling, check_derivatives
from .compiled import compiled
from .contract import exact_ends
from .errors import InvalidProblem, SolverFailure
from .families import FAMILIES, PlanProblem
from .limits import QUANTITIES
from .sampling import check_sample_count, period_instant, sample_times
from .trajectory import PiecewisePolynomial
from .validation import validate

_ADAPTER = TypeAdapter(PlanProblem)


def parse_problem(body: dict):
    """Validate a plan body; raises InvalidProblem naming every broken field and rule."""
    return validate(_ADAPTER, body)


@dataclass(frozen=True)
class DurationRounding:
    """The stretch of ``duration_rounding: "up_to_period"``: t' = t0 + factor (t - t0).

    factor: new duration / old duration (>= 1; 1 when already whole); duration: the new one, periods x
    period [s]; period: the sample period [s]; periods: the whole number of periods; unrounded_duration [s];
    notes: side effects (non-zero boundary velocities and accelerations are divided by factor and factor^2)."""

    factor: float
    duration: float
    period: float
    periods: int
    unrounded_duration: float
    notes: tuple[str, ...] = ()


EXACT_TOLERANCE = 1e-8
"""A given value replaces the evaluated one only when they agree within this, relative to the problem's scale
(planner.qp.CONDITION_TOLERANCE, which every solve already meets): never a value the motion does not have."""


def exact_states(problem, trajectory: PiecewisePolynomial, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The knot states (3, m+1, dof) with the body's own values written in: the knot positions at the breaks
    (every break when the trajectory's breaks are the problem's knots, else the first and last), and the
    boundary velocities and accelerations (``problem.boundary_derivatives()``) at the first and last break.

    Each given value replaces the evaluated one where they agree within EXACT_TOLERANCE of the scale (the
    largest given position, velocity x h, acceleration x h^2, h the end segment's duration (at least 1e-6 of
    the whole): position units, as the solve's condition check), so a rounding error such as 0.9999999999999982 for 1 goes, while a value
    the family does not impose is never written. Returns (states, exact (3, m+1, dof) bool)."""
    states = states.copy()
    return states, _write_exact(problem, trajectory, states)


def _write_exact(problem, trajectory: PiecewisePolynomial, states: np.ndarray) -> np.ndarray:
    """exact_states on states (3, m+1, dof) in place (Plan.knot_states' own fresh array needs no copy); returns exact."""
    exact = np.zeros(states.shape, dtype=bool)
    positions = np.asarray(problem.knot_positions, dtype=float)
    derivatives = problem.boundary_derivatives()
    intervals, floor = trajectory.intervals, 1e-6 * trajectory.duration  # floor: a zero-length end phase weighs nothing
    dof = states.shape[2]
    first, last = max(float(intervals[0]), floor), max(float(intervals[-1]), floor)
    given, where = np.empty((len(derivatives), dof)), np.empty((len(derivatives), 3))
    for g, ((end, order), value) in enumerate(derivatives.items()):
        given[g] = value  # (dof,), or one value for every joint
        where[g] = (order, 0.0 if end == "start" else -1.0, (first if end == "start" else last) ** order)
    every = positions.shape[0] == states.shape[1]  # every knot's position, else the first and last
    _write_given(states, exact, positions, every, given, where, EXACT_TOLERANCE)
    return exact


@compiled
def _write_given(states, exact, positions, every, values, where, tolerance):
    """exact_states in place, in one compiled pass (numpy's per-call cost would dominate at a few joints): the knot positions
    (K, dof) at every break (every) or their first and last row at the first and last break, and k given values (k, dof), each
    of derivative order where[g, 0] at the first (where[g, 1] 0) or last (-1) break with weight where[g, 2], replace the
    evaluated states where within tolerance x the largest |value| x weight (the positions' weight 1), and are flagged in exact."""
    last = states.shape[1] - 1
    rows = np.arange(positions.shape[0]) if every else np.array([0, positions.shape[0] - 1])
    knots = rows if every else np.array([0, last])  # where each of those rows is written
    scale = 0.0
    for r in rows:
        for j in range(positions.shape[1]):
            scale = max(scale, abs(positions[r, j]))
    for g in range(values.shape[0]):
        for j in range(values.shape[1]):
            scale = max(scale, abs(values[g, j]) * where[g, 2])
    bound = tolerance * scale
    for k in range(rows.size):
        r, at = rows[k], knots[k]
        for j in range(positions.shape[1]):
            if abs(states[0, at, j] - positions[r, j]) <= bound:
                states[0, at, j] = positions[r, j]
                exact[0, at, j] = True
    for g in range(values.shape[0]):
        order, at, weight = int(where[g, 0]), 0 if where[g, 1] == 0.0 else last, where[g, 2]
        for j in range(values.shape[1]):
            if abs(states[order, at, j] - values[g, j]) * weight <= bound:
                states[order, at, j] = values[g, j]
                exact[order, at, j] = True


class Peaks:
    """Exact extremes per joint of velocity, acceleration and jerk (from the roots of the next derivative).

    value: (3, dof) signed value at the maximum of |quantity|; time: (3, dof) its instant [s]; rows in
    ``planner.limits.QUANTITIES`` order. ``peaks["velocity"]`` gives that row's (value (dof,), time (dof,))."""

    quantities = QUANTITIES

    def __init__(self, peak_lists: dict):
        self._peak = peak_lists  # Plan.peak_lists: {quantity: (values, instants)}, a float per joint

    @cached_property
    def value(self) -> np.ndarray:
        return np.array([self._peak[q][0] for q in QUANTITIES])

    @cached_property
    def time(self) -> np.ndarray:
        return np.array([self._peak[q][1] for q in QUANTITIES])

    def __getitem__(self, quantity: str) -> tuple[np.ndarray, np.ndarray]:
        row = QUANTITIES.index(quantity)
        return self.value[row], self.time[row]

    def __repr__(self) -> str:
        return "Peaks(" + ", ".join(f"{q}={np.round(self.value[i], 6).tolist()}" for i, q in enumerate(QUANTITIES)) + ")"


class KnotStates:
    """Position, velocity and acceleration at every break: time (m+1,) [s]; position, velocity,
    acceleration (m+1, dof) (at the last break from the left, elsewhere from the right)."""

    def __init__(self, breaks: np.ndarray, states: np.ndarray):
        self.time, self.states = breaks, states  # states: (3, m+1, dof)

    @property
    def position(self) -> np.ndarray:
        return self.states[0]

    @property
    def velocity(self) -> np.ndarray:
        return self.states[1]

    @property
    def acceleration(self) -> np.ndarray:
        return self.states[2]

    def __repr__(self) -> str:
        return f"KnotStates(knots={self.time.size}, dof={self.states.shape[2]})"


class Plan:
    """A solved problem: its trajectory and the exact analysis of it (computed on first use).

    problem: the validated request (a family's model); trajectory: the PiecewisePolynomial (the uniformly
    scaled one when ``time_scaling.applied``); solver: {"backend", "solve_time_s"}; peaks: Peaks;
    position_range: PositionRange, the exact position extremes per joint and their instants; knots:
    KnotStates; limits_check: LimitsCheck (position limits included), or None without limits;
    robot: the planner.robots.Robot of the problem's ``robot``, or None;
    time_scaling: TimeScaling, or None without velocity/acceleration/jerk limits (position limits alone
    leave no factor to find: scaling does not change positions) or with time_scaling "none". ``scaled()``
    is the uniformly scaled Plan; ``planner.contract.response(plan)`` its JSON.
    """

    def __init__(
        self,
        problem,
        trajectory: PiecewisePolynomial,
        solver: dict,
        *,
        peak_lists: dict | None = None,
        knots: np.ndarray | None = None,
        time_scaling: TimeScaling | None = None,
        position_range: PositionRange | None = None,
        exact: np.ndarray | None = None,
        duration_rounding: DurationRounding | None = None,
    ):
        self.problem, self.trajectory, self.solver = problem, trajectory, solver
        self._peak_lists, self._knots, self.time_scaling = peak_lists, knots, time_scaling
        self._position_range = position_range
        self._exact = exact  # (3, m+1, dof) bool: the knot states that are the body's own values, written exactly
        self.duration_rounding = duration_rounding

    # --- the analysis, computed once ---
    @property
    def peak_lists(self) -> dict:
        """{quantity: (signed values, instants)}, plain lists of a float per joint (the form the analysis and the contract read;
        ``peaks`` is the same as arrays)."""
        if self._peak_lists is None:  # a peak at a knot carries the knot's own value and instant (a builder's known peaks are its own)
            self._peak_lists = analysis.knot_peaks(analysis.peaks(self.trajectory), self.trajectory.breaks, self.knot_states)
        return self._peak_lists

    @property
    def position_range(self) -> PositionRange:
        """Exact position extremes per joint: minimum, maximum (dof,) and their instants [s]."""
        if self._position_range is None:  # an extreme at a knot carries the knot's own value and instant
            self._position_range = analysis.knot_extremes(analysis.position_range(self.trajectory), self.trajectory.breaks, self.knot_states[0])
        return self._position_range

    @property
    def position_violations(self) -> list | None:
        """The position violations (planner.analysis.Violation, quantity "position"), or None without limits.position."""
        bounds = self.problem.position_bounds
        return None if bounds is None else analysis.position_violations(self.position_range, bounds)

    @property
    def robot(self):
        """The planner.robots.Robot of the problem's ``robot``, or None: the process's one model of it (a catalogue robot cached by
        name, a DH or URDF one by the hash of its spec, built once), with a Pinocchio workspace of its own."""
        return self.problem.robot_model

    @property
    def knot_states(self) -> np.ndarray:
        """(3, m+1, dof) position, velocity, acceleration at the breaks; where the body gives a value (a knot
        position, a boundary velocity or acceleration) it is that value exactly (see exact_states)."""
        if self._knots is None:
            knots = self.trajectory.knot_states(3)  # a fresh array: written in place
            self._exact = _write_exact(self.problem, self.trajectory, knots)
            self._knots = knots
        return self._knots

    @property
    def exact_knot_states(self) -> np.ndarray:
        """(3, m+1, dof) bool: True where knot_states holds the body's own value (written, not evaluated)."""
        if self._exact is None:
            if self._knots is None:
                self.knot_states  # noqa: B018 (computes both)
            else:
                self._exact = np.zeros(self._knots.shape, dtype=bool)
        return self._exact

    @property
    def peaks(self) -> Peaks:
        return Peaks(self.peak_lists)

    @property
    def knots(self) -> KnotStates:
        return KnotStates(self.trajectory.breaks, self.knot_states)

    @property
    def limits_check(self) -> LimitsCheck | None:
        return analysis.limits_check(self.peak_lists, self.problem.limit_arrays, self.position_violations)

    # --- shape ---
    @property
    def method(self) -> str:
        return self.problem.method

    @property
    def dof(self) -> int:
        return self.trajectory.dof

    @property
    def duration(self) -> float:
        """[s]"""
        return self.trajectory.duration

    @property
    def breaks(self) -> np.ndarray:
        """(m+1,) [s]"""
        return self.trajectory.breaks

    # --- transformations ---
    def scaled(self) -> Plan:
        """The uniformly scaled Plan (t' = t0 + factor (t - t0), factor from ``time_scaling``): derivatives of
        order r divided by factor^r, instants stretched about the start, positions unchanged. Raises
        InvalidProblem when the problem has no velocity, acceleration or jerk limits, or when the scaled motion
        cannot be represented."""
        scaling = self.time_scaling
        if scaling is None:
            if not self.problem.limit_arrays:
                if self.problem.position_bounds is not None:
                    raise InvalidProblem(
                        "a plan with position limits only has no time scaling to apply: uniform scaling does not change positions",
                        loc=("limits",),
                    )
                raise InvalidProblem("a plan without limits has no time scaling to apply", loc=("limits",))
            scaling = analysis.time_scaling(
                self.trajectory, self.peak_lists, self.knot_states, self.problem.limit_arrays, applied=True, position=self.position_violations
            )
        elif scaling.applied:
            return self
        else:
            analysis.require_scalable(scaling.factor, True)
        applied = TimeScaling(scaling.factor, scaling.duration, scaling.binding, True, scaling.notes)
        return self._stretched(scaling.factor, applied, None, rebind=True)  # no longer on whole periods: no rounding record

    def _stretched(
        self, factor: float, time_scaling: TimeScaling | None, rounding: DurationRounding | None, end: float | None = None, rebind: bool = False
    ) -> Plan:
        """The Plan scaled uniformly by factor about its start (t' = t0 + factor (t - t0)), with these records;
        end: the exact last break to set (a whole number of periods), else t0 + factor (tf - t0). The solver's
        instants (binding phases, arrival times) follow the motion; rebind (the scaling to the limits): the binding
        phases are found again on the scaled motion, where its limits now bind."""
        trajectory = self.trajectory.scale_time(factor)
        if end is not None and end != trajectory.end_time:  # the whole number of periods as the sample grid computes it
            breaks = trajectory.breaks.copy()
            breaks[-1] = end
            trajectory = PiecewisePolynomial(
                breaks, trajectory.coefficients, trajectory.degrees if trajectory.mixed_degrees else None, trajectory.extrapolate
            )
        check_derivatives(trajectory)  # derivatives above the third divide by factor^4 or more
        knots = self.knot_states * (1.0 / factor) ** np.arange(3.0)[:, None, None]
        peak = analysis.knot_peaks(analysis.scaled_peaks(self.peak_lists, factor, self.trajectory.start_time), trajectory.breaks, knots)
        extremes = self.position_range.scaled(factor, self.trajectory.start_time)  # the same positions, as the peaks: mapped
        if end is not None:  # an extreme at the end stays at the end (the whole number of periods)
            last = self.trajectory.end_time
            earlier = self.position_range
            extremes = PositionRange(
                extremes.minimum,
                np.where(earlier.minimum_time == last, end, extremes.minimum_time),
                extremes.maximum,
                np.where(earlier.maximum_time == last, end, extremes.maximum_time),
            )
        return Plan(
            self.problem,
            trajectory,
            _stretched_solver(self.solver, factor, self.trajectory, trajectory, self.problem.limit_arrays if rebind else None),
            peak_lists=peak,
            knots=knots,
            time_scaling=time_scaling,
            position_range=extremes,
            exact=self.exact_knot_states,
            duration_rounding=rounding,
        )

    def rounded_to_period(self, period: float) -> Plan:
        """The Plan stretched uniformly to a whole number of sample periods [s]: duration n period with
        n = ceil(duration / period) (n = duration / period when that is whole within 1e-12 relative: factor
        1), every sample step then exactly one period. A reported time scaling is restated for the stretched
        motion (factor / stretch, the same scaled duration); an applied one is kept. Scaling by >= 1 only
        lowers the peaks: a motion within its limits stays within them."""
        start, duration = self.trajectory.start_time, self.duration
        check_sample_count(self.problem, duration / period * (1 + 1e-12), period, duration)
        ratio = duration / period
        nearest = round(ratio)
        if duration == 0.0:  # a standstill of zero length (planner.profiles.synchronization.standstill): no period to fill
            periods, factor = 0, 1.0
        elif nearest >= 1 and abs(ratio - nearest) <= 1e-12 * ratio:  # already whole (up to rounding): factor 1
            periods, factor = nearest, 1.0
        else:
            periods = math.ceil(ratio)
            factor = periods * period / duration
        end = period_instant(start, period, periods)  # the last instant of the sample grid, by its rule
        notes = analysis.boundary_notes(self.trajectory, self.knot_states) if factor != 1.0 else []
        rounding = DurationRounding(factor, end - start, period, periods, duration, tuple(notes))
        scaling = self.time_scaling
        if scaling is not None and not scaling.applied:
            binding = scaling.binding
            if binding is not None:
                binding = Binding(binding.joint, binding.quantity, start + factor * (binding.time - start), binding.scaled_time)
            scaling = TimeScaling(scaling.factor / factor, scaling.duration, binding, False, scaling.notes)
        return self._stretched(factor, scaling, rounding, end)

    def sample_times(self) -> np.ndarray:
        """(T,) the problem's sample instants over the trajectory (``samples`` or ``sample_period``) [s]."""
        return sample_times(self.problem, self.trajectory.start_time, self.trajectory.end_time)

    def __repr__(self) -> str:
        return f"Plan(method={self.method!r}, dof={self.dof}, duration={self.duration:.6g}, trajectory={self.trajectory!r})"


STRETCHED_SOLVER_TIMES = ("binding_phases", "arrival_times")
"""Solver info holding instants of the motion (the profile families'): stretched with it."""


def _stretched_solver(solver: dict, factor: float, before: PiecewisePolynomial, after: PiecewisePolynomial, limits: dict | None) -> dict:
    """The solver info with its instants in the stretched motion's time: t' = t0 + factor (t - t0), the end exactly the
    new end; with limits ({quantity: (dof,)}), the binding phases found on the stretched motion instead (where they bind now)."""
    if not any(key in solver for key in STRETCHED_SOLVER_TIMES) or (factor == 1.0 and limits is None):
        return solver
    start, end, new_end = before.start_time, before.end_time, after.end_time

    def stretch(t: float) -> float:
        return new_end if t == end else start + factor * (t - start)

    solver = dict(solver)
    if "binding_phases" in solver and limits is not None:
        from .profiles.synchronization import trajectory_binding_phases  # the profile families' own rule

        solver["binding_phases"] = trajectory_binding_phases(after, limits)
    elif "binding_phases" in solver:
        solver["binding_phases"] = [
            {**phase, "start_time": stretch(phase["start_time"]), "end_time": stretch(phase["end_time"])} for phase in solver["binding_phases"]
        ]
    if "arrival_times" in solver:
        solver["arrival_times"] = [stretch(float(t)) for t in solver["arrival_times"]]
    return solver


UNIT_SUSPECT_RATIO = 10.0
"""A motion this many times beyond a robot's own limits (rad and m) gets a note on units: the same motion in degrees is
57.3 times its value in rad, in position and every derivative."""


def robot_units_note(problem, peak: dict, limits: dict[str, np.ndarray], position_violations: list | None) -> str | None:
    """A note when the limits taken from the problem's robot (in rad and m) are exceeded UNIT_SUSPECT_RATIO times or more:
    peak: {quantity: (signed values (dof,), instants)}; limits: {quantity: (dof,)}. None otherwise."""
    sources = problem.limit_sources or {}
    ratios = []  # (ratio, quantity, joint)
    for quantity, source in sources.items():
        if source != "robot":
            continue
        if quantity in limits:
            excess = np.abs(np.asarray(peak[quantity][0], dtype=float)) / limits[quantity]
            joint = int(np.argmax(excess))
            ratios.append((float(excess[joint]), quantity, joint))
        elif quantity == "position":
            ratios += [(abs(v.peak) / abs(v.limit), "position", v.joint) for v in position_violations or () if v.limit != 0]
    if not ratios or max(ratios)[0] < UNIT_SUSPECT_RATIO:
        return None
    ratio, quantity, joint = max(ratios)
    return (
        f"the motion is {ratio:.3g} times beyond robot {problem.robot_model.name}'s own {quantity} limit (joint {joint}): the robot's limits "
        "are in rad and m (rad/s, m/s and so on for prismatic joints), so positions are read in rad and m; if the positions are in "
        "degrees, give them in rad (times pi/180)"
    )


def solve(body, *, time_scaling: str | None = None) -> Plan:
    """Solve a plan body (a dict, validated here) or an already validated problem: the ``Plan``.

    time_scaling: overrides the problem's own (``report`` | ``apply`` | ``none``; default: the problem's, which
    is ``report`` when limits are given). Raises InvalidProblem, InfeasibleProblem, SolverFailure (typed).
    Floating-point overflow in extreme units is not warned about: the result is checked for finiteness and
    a non-finite one raises SolverFailure, as does any OverflowError or ZeroDivisionError on the way."""
    problem = body if isinstance(body, BaseModel) else parse_problem(body)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"), overflow_is_typed():
        return solve_guarded(problem, time_scaling)


def solve_guarded(problem, time_scaling: str | None = None) -> Plan:
    """solve for a validated problem, inside the caller's floating-point guards (np.errstate ignoring over, invalid and
    divide, and overflow_is_typed): planner.plan(body) holds them once around the solve and its response."""
    solution = FAMILIES[problem.method].solve(problem)
    trajectory, solver = solution.trajectory, solution.solver
    check_derivatives(trajectory, solution.bound)  # before the peaks: root finding on infinities would fail untyped
    # a builder that knows the exact peaks and knot states from its phases (planner.profiles.synchronization) gives them in its
    # Solution: the values the roots of the next derivative and the evaluation at the breaks would give, without computing them
    knots, exact = (None, None) if solution.knot_states is None else exact_states(problem, trajectory, solution.knot_states)
    result = Plan(problem, trajectory, solver, peak_lists=solution.peaks, knots=knots, exact=exact)
    limits = problem.limit_arrays
    mode = problem.scaling_mode if time_scaling is None else time_scaling
    if mode != "none" and limits:
        position = result.position_violations
        result.time_scaling = analysis.time_scaling(
            trajectory, result.peak_lists, result.knot_states, limits, applied=mode == "apply", position=position
        )
        units = robot_units_note(problem, result.peak_lists, limits, position)
        if units is not None:
            result.time_scaling.notes.insert(0, units)
        if mode == "apply":
            result = result.scaled()
    if problem.duration_rounding == "up_to_period":
        result = result.rounded_to_period(problem.sample_period)
    return result


def warm_up() -> None:
    """Load what the first request would otherwise wait for: the QP solvers' plugins (planner.qp.warm_up) and the compiled
    kernels (warm_kernels)."""
    from .qp import warm_up as warm_solvers

    warm_solvers()
    warm_kernels()


def warm_kernels() -> None:
    """Compile, or load from numba's cache, the compiled kernels: the profiles' closed forms (planner.profiles.kernels), the
    trajectory's (a cubic's peaks, the samples, the knot states), the finiteness check, the response's exact ends and
    exact_states' pass. Compiled once per machine (some 10 s), then loaded in a fraction of a second."""
    from .profiles import kernels

    kernels.warm_up()
    cubic = PiecewisePolynomial(np.array([0.0, 1.0]), np.zeros((1, 1, 4)))
    cubic.peaks()
    cubic.sample(np.array([0.0, 1.0]), 4)
    cubic.knot_states(3)
    check_derivatives(cubic)
    exact_ends(np.zeros((4, 2, 1)), np.zeros((3, 2, 1)), np.zeros((3, 2, 1), dtype=bool))
    states = np.zeros((3, 2, 1))
    for every in (True, False):
        _write_given(
            states,
            np.zeros(states.shape, dtype=bool),
            np.zeros((2, 1)),
            every,
            np.zeros((1, 1)),
            np.array([[0.0, 0.0, 1.0]]),
            EXACT_TOLERANCE,
        )


class overflow_is_typed:
    """Turn the arithmetic errors Python raises (OverflowError from float ** and math functions,
    ZeroDivisionError, FloatingPointError under np.errstate(raise)) into SolverFailure, a 422 that says
    the result overflows floating point: the safety net behind the precise checks (a class: it runs on
    every request)."""

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, error, traceback) -> bool:
        if kind is not None and issubclass(kind, (OverflowError, ZeroDivisionError, FloatingPointError)):
            raise SolverFailure(f"{analysis.OVERFLOW_MESSAGE} ({type(error).__name__}: {error})") from error
        return False
