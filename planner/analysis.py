"""Exact analysis of a trajectory: peaks, position extremes, the limit check and uniform time scaling.

The results are small typed records (``PositionRange``, ``LimitsCheck``, ``TimeScaling``) held by a
``planner.Plan``; the peaks travel as ``{quantity: (signed values, instants)}`` with a float per joint each
(plain floats are quicker than numpy calls for a few joints, and the JSON contract is built from them directly).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from .compiled import compiled
from .errors import InvalidProblem, SolverFailure
from .limits import LIMIT_TOLERANCE, POSITION, QUANTITY_ORDER, position_slack
from .trajectory import PiecewisePolynomial

_ORDERS = tuple(QUANTITY_ORDER.values())
_FLOAT_MIN, _FLOAT_MAX = sys.float_info.min, sys.float_info.max


@dataclass(frozen=True)
class PositionRange:
    """Exact position extremes per joint over the whole motion: minimum, maximum (dof,) and their instants
    minimum_time, maximum_time (dof,) [s]. Candidates are every segment's ends and the real roots of its
    velocity in it; ties go to the earliest segment."""

    minimum: np.ndarray
    minimum_time: np.ndarray
    maximum: np.ndarray
    maximum_time: np.ndarray

    def scaled(self, factor: float, start: float) -> PositionRange:
        """The extremes of the motion scaled uniformly by factor about start: the same values at start + factor (t - start)."""
        return PositionRange(self.minimum, start + factor * (self.minimum_time - start), self.maximum, start + factor * (self.maximum_time - start))

    def __repr__(self) -> str:
        return f"PositionRange(minimum={np.round(self.minimum, 6).tolist()}, maximum={np.round(self.maximum, 6).tolist()})"


@dataclass(frozen=True)
class Violation:
    """A limit exceeded: joint (index), quantity, the signed exact peak, the limit and the peak's instant [s].

    For quantity "position" the peak is the exact extreme beyond its bound (the minimum below min, or the
    maximum above max) and limit is that bound."""

    joint: int
    quantity: str
    peak: float
    limit: float
    time: float


@dataclass(frozen=True)
class LimitsCheck:
    """satisfied: every exact peak is within its limit (planner.limits.LIMIT_TOLERANCE); violations: the others."""

    satisfied: bool
    violations: list[Violation] = field(default_factory=list)


@dataclass(frozen=True)
class Binding:
    """What sets the uniform time-scaling factor: joint, quantity, its instant in the unscaled motion and in
    the scaled one [s]."""

    joint: int
    quantity: str
    time: float
    scaled_time: float


@dataclass(frozen=True)
class TimeScaling:
    """The minimal uniform time scaling t' = t0 + factor (t - t0) that meets the limits.

    factor: new duration / old duration; duration: the scaled duration [s]; binding: None for a motion that
    does not move; applied: the plan holding it is the scaled one; notes: side effects (non-zero boundary
    velocities and accelerations are divided by factor and factor^2)."""

    factor: float
    duration: float
    binding: Binding | None
    applied: bool
    notes: list[str]


OVERFLOW_MESSAGE = "the result overflows floating point (non-finite numbers); rescale the units of times or positions"
SCALABLE = (sys.float_info.min ** (1 / 3), sys.float_info.max ** (1 / 3))
"""Factors k that time scaling can apply: k^r, r = 1..3, and their inverses stay normal floats (2.8e-103, 5.6e102)."""


def require_scalable(factor: float, applied: bool) -> None:
    """Raise InvalidProblem (loc limits) when the time-scaling factor cannot be represented (below the
    smallest normal float), or, applied, when the scaled motion cannot: its derivatives of order r divide
    by factor^r, which must stay a normal float for r = 1..3 (SCALABLE)."""
    if not factor >= sys.float_info.min:
        raise InvalidProblem(
            f"time scaling by the factor {factor!r} underflows floating point (below {sys.float_info.min:.3g}): the limits are "
            "out of proportion with the motion: check the limits' units",
            loc=("limits",),
        )
    if applied and not SCALABLE[0] <= factor <= SCALABLE[1]:
        raise InvalidProblem(
            f"time scaling by the factor {factor:.3g} overflows floating point: the scaled jerk and coefficients divide by "
            f"factor^3, which must lie within [{sys.float_info.min:.3g}, {sys.float_info.max:.3g}] (a factor within "
            f"[{SCALABLE[0]:.3g}, {SCALABLE[1]:.3g}]); the limits are out of proportion with the motion: check the limits' units",
            loc=("limits",),
        )


def peaks(trajectory: PiecewisePolynomial) -> dict[str, tuple[list[float], list[float]]]:
    """{quantity: (signed values, instants)} at max |velocity|, |acceleration|, |jerk|: a float per joint each."""
    value, times = trajectory.peaks(_ORDERS)
    value, times = value.tolist(), times.tolist()
    return {q: (value[i], times[i]) for i, q in enumerate(QUANTITY_ORDER)}


def position_range(trajectory: PiecewisePolynomial) -> PositionRange:
    """The exact position extremes of a trajectory per joint (one root pass: the roots of the velocity)."""
    values, tau = trajectory.segment_extremes(0)  # (m, dof, k)
    m, dof, k = values.shape
    values = values.transpose(1, 0, 2).reshape(dof, m * k)  # segment-major: the earliest candidate first
    tau = tau.transpose(1, 0, 2).reshape(dof, m * k)
    joints = np.arange(dof)
    out = []
    for best in (values.argmin(axis=1), values.argmax(axis=1)):
        segment = best // k
        out += [values[joints, best], trajectory.breaks[segment] + tau[joints, best] * trajectory.intervals[segment]]
    return PositionRange(*out)


KNOT_WINDOW = 1e-4
"""An extreme this close to a break (a fraction of the longer adjacent segment) may be that knot: a velocity root of
multiplicity r there is found some eps^(1/r) away (1.5e-8 for the double root of a rest-to-rest end)."""
KNOT_AGREEMENT = 1e-12
"""... and is, when its value agrees with the knot's within this fraction of the joint's position scale (rounding)."""


def knot_extremes(extremes: PositionRange, breaks: np.ndarray, positions: np.ndarray) -> PositionRange:
    """The extremes with the knots' own values and instants where an extreme is a knot.

    breaks: (m+1,) [s]; positions: (m+1, dof) the positions at the breaks (the body's own values where it gives
    them, planner.plan.exact_states). An extreme within KNOT_WINDOW of a break whose value agrees with the knot's
    within KNOT_AGREEMENT is that knot: its value and its break exactly (the root found beside a rest-to-rest end
    reads 9.99999999999996 at 1.99999997 for a goal of 10 at 2). A knot beyond an extreme (the body's value past
    the evaluated polynomial's) is the extreme. Ties keep the earliest instant."""
    m = breaks.size - 1
    if m < 1:
        return extremes
    intervals = np.diff(breaks)
    window = KNOT_WINDOW * np.maximum(np.append(intervals, 0.0), np.insert(intervals, 0, 0.0))  # (m+1,) the longer neighbour
    scale = np.maximum(np.abs(positions).max(axis=0), np.maximum(np.abs(extremes.minimum), np.abs(extremes.maximum)))
    joints = np.arange(positions.shape[1])
    out = []
    for sign, value, at in ((-1.0, extremes.minimum, extremes.minimum_time), (1.0, extremes.maximum, extremes.maximum_time)):
        right = np.searchsorted(breaks, at).clip(1, m)
        nearest = np.where(at - breaks[right - 1] <= breaks[right] - at, right - 1, right)
        knot = positions[nearest, joints]
        snap = (np.abs(at - breaks[nearest]) <= window[nearest]) & (np.abs(value - knot) <= KNOT_AGREEMENT * scale)
        value, at = np.where(snap, knot, value), np.where(snap, breaks[nearest], at)
        extreme_knot = (sign * positions).argmax(axis=0)  # the earliest knot of the largest (smallest) position
        best = positions[extreme_knot, joints]
        beyond = sign * best > sign * value
        out += [np.where(beyond, best, value), np.where(beyond, breaks[extreme_knot], at)]
    return PositionRange(*out)


def knot_peaks(peak: dict, breaks: np.ndarray, states: np.ndarray) -> dict:
    """The velocity and acceleration peaks with the end states' own values and instants where a peak is at an end
    (as knot_extremes for positions): a peak within KNOT_WINDOW of the first or last break whose value agrees with
    that end's within KNOT_AGREEMENT of its size is the end's value (a given start velocity of 1.6236629, not the
    1.6236628999999998 the polynomial gives) at the break exactly, and an end state larger in magnitude than the peak
    is the peak. Only the ends: there the knot states hold the body's given values; at interior breaks they are the
    polynomial's own, as the candidates. The jerk has no knot states and is kept. peak: as from peaks; breaks (m+1,)
    [s]; states (>=3, m+1, dof) the knot states (planner.plan.exact_states). Plain floats: a few per joint."""
    m = breaks.size - 1
    if m < 1:
        return peak
    (first, second), (before_last, last) = breaks[:2].tolist(), breaks[-2:].tolist()
    windows = (KNOT_WINDOW * (second - first), KNOT_WINDOW * (last - before_last))
    ends = states[1:3, :: max(m, 1)].tolist()  # [velocity, acceleration][first, last][joint]
    out = dict(peak)
    for row, quantity in enumerate(("velocity", "acceleration")):
        values, instants = list(peak[quantity][0]), list(peak[quantity][1])
        at_ends = ((first, windows[0], ends[row][0]), (last, windows[1], ends[row][1]))
        for j, (value, at) in enumerate(zip(values, instants)):
            for instant, window, end_states in at_ends:
                state = end_states[j]
                if abs(at - instant) <= window and abs(value - state) <= KNOT_AGREEMENT * abs(value):
                    value, at = state, instant
                elif abs(state) > abs(value):
                    value, at = state, instant
            values[j], instants[j] = value, at
        out[quantity] = (values, instants)
    return out


def position_violations(extremes: PositionRange, bounds: np.ndarray) -> list[Violation]:
    """The position violations of a motion with these extremes against bounds (2, dof) [min; max]: the
    minimum below min or the maximum above max by more than planner.limits.position_slack (at the motion's
    own position scale), joint by joint. A bound may be infinite (none on that side)."""
    lower, upper = bounds.tolist()
    scale = np.maximum(np.abs(extremes.minimum), np.abs(extremes.maximum))
    slack = position_slack(bounds[0], bounds[1], scale).tolist()
    out = []
    for j, (low, at_low, high, at_high) in enumerate(
        zip(extremes.minimum.tolist(), extremes.minimum_time.tolist(), extremes.maximum.tolist(), extremes.maximum_time.tolist())
    ):
        if not low >= lower[j] - slack[j]:
            out.append(Violation(j, POSITION, low, lower[j], at_low))
        if not high <= upper[j] + slack[j]:
            out.append(Violation(j, POSITION, high, upper[j], at_high))
    return out


def position_check(trajectory: PiecewisePolynomial, bounds: np.ndarray | None) -> list[Violation]:
    """The position violations of a motion against bounds (2, dof) [min; max], or [] when bounds is None."""
    return [] if bounds is None else position_violations(position_range(trajectory), bounds)


def position_message(violation: Violation) -> str:
    """A position violation in words: joint, extreme, instant, the bound it leaves."""
    side = "below its min" if violation.peak < violation.limit else "above its max"
    return f"joint {violation.joint} reaches position {violation.peak:.9g} at t={violation.time:.6g}, {side} {violation.limit:.9g} (limits.position)"


def limits_check(peak: dict, limits: dict[str, np.ndarray], position: list[Violation] | None = None) -> LimitsCheck | None:
    """Every (joint, quantity) whose exact peak exceeds its limit, at its worst instant; None without limits.
    peak: as from peaks; position: the position violations (position_violations) when limits.position is
    given, else None; they are listed first (derivative order 0)."""
    if not limits and position is None:
        return None
    violations = list(position or ())
    allowance = 1 + LIMIT_TOLERANCE
    for q, limit in limits.items():
        value, at = peak[q]
        for j, (v, bound) in enumerate(zip(value, limit.tolist())):
            if abs(v) > bound * allowance:
                violations.append(Violation(j, q, v, bound, at[j]))
    return LimitsCheck(not violations, violations)


def scaling_factor(peak: dict, limits: dict[str, np.ndarray]) -> tuple[float, tuple[int, str, float] | None]:
    """Minimal uniform factor k = max_{j,r} (|peak_r| / limit_r)^(1/r) and the binding (joint, quantity, time).

    peak: as from peaks. A few numbers per joint: plain floats are quicker than numpy calls here."""
    best, binding = 0.0, None
    smallest, largest = _FLOAT_MIN, _FLOAT_MAX
    for q, limit in limits.items():
        value, at = peak[q]
        power = 1.0 / QUANTITY_ORDER[q]
        for j, (v, bound) in enumerate(zip(value, limit.tolist())):
            ratio = abs(v) / bound
            if v and not smallest <= ratio <= largest:  # the quotient under- or overflows: root first
                k = abs(v) ** power / bound**power
            else:
                k = ratio**power
            if k > best or (binding is None and v):  # a moving joint binds even where k underflows to 0
                best, binding = k, (j, q, at[j])
    return best, binding


def scaled_peaks(peak: dict, factor: float, start: float) -> dict:
    """The peaks of the motion scaled by factor about start: values / factor^r at start + factor (t - start).

    factor: within SCALABLE (the caller checks), so factor^r is a normal float."""
    out = {}
    for q, (value, at) in peak.items():
        divisor = factor ** QUANTITY_ORDER[q]
        out[q] = ([v / divisor for v in value], [start + factor * (t - start) for t in at])
    return out


def boundary_notes(trajectory: PiecewisePolynomial, knots: np.ndarray | None = None) -> list[str]:
    """Scaling divides boundary velocity by k and acceleration by k^2: say so where they are non-zero.

    knots: (>=3, m+1, dof) knot states if already computed (trajectory.knot_states(3))."""
    states = trajectory.knot_states(3) if knots is None else knots
    ends = states[:3, :: max(1, states.shape[1] - 1)].tolist()  # [position/velocity/acceleration][start/end][joint]
    threshold = 1e-9 * max(1.0, *map(abs, ends[0][0]), *map(abs, ends[0][-1]))
    notes = []
    for order, name, power in ((1, "velocity", "k"), (2, "acceleration", "k^2")):
        for values, end in zip(ends[order], ("start", "end")):
            if max(map(abs, values)) > threshold:
                listed = ", ".join([f"joint {j}: {x:.6g}" for j, x in enumerate(values) if abs(x) > threshold])
                notes.append(f"{end} {name} is non-zero ({listed}); uniform scaling divides it by {power}")
    return notes


def position_notes(violations: list[Violation], factor: float, start: float) -> list[str]:
    """Say that uniform scaling leaves positions unchanged, for each joint whose position leaves its bounds
    (instants in the planned motion, and in the one scaled by factor about start)."""
    notes = []
    for v in violations:
        side = "below its min" if v.peak < v.limit else "above its max"
        notes.append(
            f"joint {v.joint} position {v.peak:.9g} at t={v.time:.6g} (t={start + factor * (v.time - start):.6g} scaled) is {side} "
            f"{v.limit:.9g}: uniform time scaling does not change positions and cannot fix this (the factor meets the velocity, "
            "acceleration and jerk limits given, not the position's); move the knots, or with via_points use enforce_limits"
        )
    return notes


def time_scaling(
    trajectory: PiecewisePolynomial,
    peak: dict,
    knots: np.ndarray,
    limits: dict[str, np.ndarray],
    applied: bool,
    position: list[Violation] | None = None,
) -> TimeScaling:
    """The minimal uniform time scaling of a trajectory to its velocity, acceleration and jerk limits (limits
    non-empty).

    peak: as from peaks; knots: (3, m+1, dof) knot states; applied: the scaled motion will be built (its
    derivatives must stay representable, else InvalidProblem); position: the position violations, each
    noted as not fixable by scaling (positions are unchanged by it). Raises InvalidProblem (loc limits)
    when the factor or the scaled times cannot be represented."""
    factor, binding = scaling_factor(peak, limits)
    notes = boundary_notes(trajectory, knots)
    if binding is None:  # no motion at all: nothing to scale
        factor = 1.0
        notes.append("the motion is stationary: scaling is undefined, the duration is kept")
    start = trajectory.start_time
    if position:
        notes += position_notes(position, factor, start)
    duration = (start + factor * trajectory.duration) - start  # as the scaled breaks give it
    if not math.isfinite(duration) or not math.isfinite(start + duration):
        raise InvalidProblem(
            f"time scaling by {factor:g} overflows floating point: the scaled times are beyond {sys.float_info.max:.3g}; "
            "the limits are out of proportion with the motion: check the limits' units",
            loc=("limits",),
        )
    require_scalable(factor, applied)
    bound = None if binding is None else Binding(binding[0], binding[1], binding[2], start + factor * (binding[2] - start))
    return TimeScaling(factor, duration, bound, False, notes)


def check_derivatives(trajectory: PiecewisePolynomial, bound: float | None = None) -> None:
    """Raise SolverFailure if a number of the response would be NaN or infinite (overflow in the user's units).

    Every sample, knot state and peak is a derivative polynomial evaluated at tau in [0, 1], so it is
    bounded by n max |derivative coefficient|: when that bound is finite, so is every such number. The
    normalized and local coefficients are derivative coefficients divided by factorials, within the same
    bound. A NaN fails every comparison (and max/min propagate it).

    bound: a bound on every derivative coefficient that the builder knows (a family's Solution.bound, from the
    compiled rest-to-rest path), or None: when it is well below the limit the table is not built here."""
    if bound is not None and 4.0 * bound <= sys.float_info.max / trajectory.coefficients.shape[2]:  # 4: rounding
        return
    stack = trajectory.derivative_stack()
    if not _within(stack, sys.float_info.max / stack.shape[0]):
        raise SolverFailure(OVERFLOW_MESSAGE)


@compiled
def _within(values, largest):
    """Every value in [-largest, largest] (a NaN is not): what -largest <= values.min() and values.max() <= largest says,
    in one compiled pass (no temporaries; two numpy reductions cost more at a few segments)."""
    for x in values.flat:
        if not -largest <= x <= largest:
            return False
    return True


def check_coefficients(coefficients: np.ndarray, basis: str) -> None:
    """Raise SolverFailure if a returned coefficient is not finite: absolute ones are checked themselves (the
    others are within check_derivatives' bound)."""
    if basis == "absolute" and not (-sys.float_info.max <= float(coefficients.min()) and float(coefficients.max()) <= sys.float_info.max):
        raise SolverFailure(OVERFLOW_MESSAGE)
