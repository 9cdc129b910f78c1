"""Power-of-two units in which a min-time problem is O(1): what the peers see, and where profiles are verified.

Durations are invariant when positions and limits are scaled together (and times with them), but the peers
are not: toppra and ruckig compare against absolute tolerances (toppra's TINY = 1e-8 on the squared path
speed, ruckig's 1e-8 on the reached position and 1e-12 on the limits): what they answered before this module
is in docs/design-decisions.md ("The peers see the problem in power-of-two units").

The units: a per-joint position scale c_j = 2^e_j (about the joint's motion range, from its start position
q0_j) and a time scale T = 2^e (about the uniform-scaling duration, so that the limits bind at O(1) values).
The peers see positions (q - q0) / c_j, times t / T, limits v T / c_j, a T^2 / c_j, j T^3 / c_j, and their
durations are multiplied back by T. Powers of two make every scaling exact in floating point (np.ldexp: no
rounding, and no overflow on the way even where T / c_j alone would not be representable), so the normalized
problem is the given one, and a profile verified in these units is verified in the given ones.

Inputs that floating point cannot carry to 1e-9 are refused rather than answered: a limit or a joint's motion
range below ``MIN_PRECISE`` (a subnormal number keeps fewer than ~40 significant bits; 5e-324 keeps one, so the
JSON value 5e-324 arrives as 4.94e-324), and limits whose normalized value leaves the normal float range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SolverFailure
from ..qp import LIMIT_TOLERANCE, QUANTITY_ORDER
from ..trajectory import PiecewisePolynomial

MIN_PRECISE = 2.0**-1074 / 1e-12
"""~4.9e-312: below this a float's spacing is above 1e-12 of its value (subnormal numbers lose bits)."""
_TINY = float(np.finfo(float).tiny)


@dataclass(frozen=True)
class Normalization:
    """Exact power-of-two units of one min-time problem.

    start_time: t0 [s]; offset: (dof,) q(t0); position_exponents: (dof,) e_j with c_j = 2^e_j;
    time_exponent: e with T = 2^e [s]; limits: {quantity: (dof,) limit in normalized units};
    uniform_factor: the planned motion's minimal uniform time factor, binding: (joint, quantity, instant [s])
    of the peak that sets it, or None for a motion that does not move.
    """

    start_time: float
    offset: np.ndarray
    position_exponents: np.ndarray
    time_exponent: int
    limits: dict
    uniform_factor: float = 0.0
    binding: tuple | None = None

    @property
    def stationary(self) -> bool:
        """The planned motion does not move: there is no minimum time to find."""
        return self.binding is None or self.uniform_factor <= 0

    @classmethod
    def of(cls, trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray]) -> Normalization:
        """Units for a planned trajectory and its limits {quantity: (dof,)}; SolverFailure when they cannot be exact.

        Two stages, so that no exact peak is taken on tiny or huge numbers (a quadratic's discriminant squares
        its coefficients): first units from the coefficients' magnitudes and the planned duration, where the
        motion's range and the uniform-scaling duration are found; then the final units from those."""
        for quantity, values in limits.items():
            small = np.flatnonzero(values < MIN_PRECISE)
            if small.size:
                j = int(small[0])
                raise SolverFailure(
                    f"limits.{quantity}[{j}] = {float(values[j]):.3g} is below {MIN_PRECISE:.3g}, where floating point keeps fewer "
                    "than 40 significant bits (a subnormal number): no duration can be stated to 1e-9 relative; give the "
                    "limits and positions in larger units"
                )
        offset = trajectory.knot_values(0)[0]
        relative = trajectory.coefficients.copy()
        relative[:, :, 0] -= offset
        magnitude = np.abs(relative).max(axis=(0, 2))
        rough = cls(trajectory.start_time, offset, np.frexp(np.where(magnitude > 0, magnitude, 1.0))[1], int(np.frexp(trajectory.duration)[1]), {})
        coarse = rough.motion(trajectory)
        value, _ = coarse.peaks((0,))
        ranges = np.ldexp(np.abs(value[0]), rough.position_exponents)  # max |q_j(t) - q_j(t0)|, an excursion included
        still = ranges <= 1e-12 * np.maximum(np.abs(offset), ranges)  # no motion, or only the rounding of its positions
        small = np.flatnonzero(~still & (ranges < MIN_PRECISE))
        if small.size:
            j = int(small[0])
            raise SolverFailure(
                f"joint {j} moves only {float(ranges[j]):.3g}, below {MIN_PRECISE:.3g}, where floating point keeps fewer than 40 "
                "significant bits (a subnormal number): no duration can be stated to 1e-9 relative; give the positions "
                "and limits in larger units"
            )
        factor, binding = _uniform_factor(coarse, rough, limits)
        stationary = binding is None or factor <= 0
        with np.errstate(over="ignore"):
            uniform_duration = factor * trajectory.duration
        if not math.isfinite(uniform_duration):
            raise SolverFailure(
                "the limits are so small for this motion that its minimum time overflows floating point (uniform scaling by "
                f"a factor of {factor:.3g}); give the limits in larger units"
            )
        time_exponent = int(np.frexp(trajectory.duration if stationary else uniform_duration)[1])
        scales = ranges.copy()
        for j in np.flatnonzero(still):  # a joint that does not move: units in which its first limit is 1
            quantity, values = next(iter(limits.items()))
            scales[j] = np.ldexp(values[j], QUANTITY_ORDER[quantity] * time_exponent)
            if not (np.isfinite(scales[j]) and scales[j] >= _TINY):
                scales[j] = 1.0
        position_exponents = np.frexp(scales)[1].astype(int)
        normalized = {}
        for quantity, values in limits.items():
            value = np.ldexp(values, QUANTITY_ORDER[quantity] * time_exponent - position_exponents)
            bad = np.flatnonzero(~np.isfinite(value) | (value < _TINY))
            if bad.size:
                j = int(bad[0])
                raise SolverFailure(
                    f"limits.{quantity}[{j}] = {float(values[j]):.3g} is out of floating-point range relative to the motion "
                    f"(joint {j} moves {float(ranges[j]):.3g} in about {np.ldexp(1.0, time_exponent):.3g} s): give the limits "
                    "and positions in units nearer each other"
                )
            normalized[quantity] = value
        return cls(trajectory.start_time, offset, position_exponents, time_exponent, normalized, factor, binding)

    @property
    def time_scale(self) -> float:
        """T [s]."""
        return float(np.ldexp(1.0, self.time_exponent))

    def duration(self, normalized: float) -> float:
        """A normalized duration in s (exact: times T)."""
        return float(np.ldexp(normalized, self.time_exponent))

    def motion(self, trajectory: PiecewisePolynomial, time_exponent: int | None = None) -> PiecewisePolynomial:
        """A motion in the request's units (from start_time) in normalized units: time (t - t0) / 2^time_exponent
        (default T), positions (q - q0) / c_j. Derivatives then compare with ``limits`` when the exponent is T's."""
        exponent = self.time_exponent if time_exponent is None else time_exponent
        breaks = np.ldexp(trajectory.breaks - self.start_time, -exponent)
        coefficients = np.ldexp(trajectory.coefficients, -self.position_exponents[None, :, None])
        coefficients[:, :, 0] = np.ldexp(trajectory.coefficients[:, :, 0] - self.offset, -self.position_exponents)
        return PiecewisePolynomial(breaks, coefficients, trajectory.degrees if trajectory.mixed_degrees else None)

    def path(self, trajectory: PiecewisePolynomial) -> PiecewisePolynomial:
        """The planned path with its own time normalized to O(1) (2^e ~ its duration): toppra's path parameter."""
        return self.motion(trajectory, int(np.frexp(trajectory.duration)[1]))

    def restore(self, normalized: PiecewisePolynomial) -> PiecewisePolynomial:
        """A normalized motion back in the request's units, starting at start_time (inverse of ``motion``)."""
        breaks = self.start_time + np.ldexp(normalized.breaks, self.time_exponent)
        coefficients = np.ldexp(normalized.coefficients, self.position_exponents[None, :, None])
        coefficients[:, :, 0] += self.offset
        return PiecewisePolynomial(breaks, coefficients, normalized.degrees if normalized.mixed_degrees else None)

    def limit_ratio(self, normalized: PiecewisePolynomial, quantities=None) -> float:
        """Worst exact |peak| / limit of a normalized motion over joints and the given (default all) quantities."""
        limits = {q: v for q, v in self.limits.items() if quantities is None or q in quantities}
        ratios = limit_ratios(normalized, limits)
        return max(ratios.values()) if ratios else 0.0


def limit_ratios(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray]) -> dict[str, float]:
    """{quantity: worst exact |peak| / limit over the joints} of a trajectory against limits in its own units."""
    if not limits:
        return {}
    value, _ = trajectory.peaks([QUANTITY_ORDER[q] for q in limits])
    return {q: float(np.max(np.abs(v) / limit)) for q, v, limit in zip(limits, value, limits.values())}


def certification_factor(ratios: dict[str, float]) -> float:
    """Smallest uniform time factor k >= 1 that brings every {quantity: |peak| / limit} within 1: max over
    quantities of ratio^(1/r); 1 when every ratio already meets the limit (LIMIT_TOLERANCE)."""
    k = 1.0
    if max(ratios.values(), default=0.0) <= 1 + LIMIT_TOLERANCE:
        return k
    for quantity, ratio in ratios.items():
        k = max(k, ratio ** (1.0 / QUANTITY_ORDER[quantity]))
    return k


def _uniform_factor(coarse: PiecewisePolynomial, units: Normalization, limits: dict[str, np.ndarray]) -> tuple[float, tuple | None]:
    """k = max over joints and quantities of (|peak_r| / limit_r)^(1/r) (analysis.scaling_factor, ties to the first
    quantity and joint) and its binding (joint, quantity, instant [s]), from the exact peaks of the planned motion in
    O(1) units (coarse: positions / 2^e_j, time / 2^e). The limit in those units, m 2^E (frexp, E = E_v + r e - e_j),
    is never formed: with E = r q + rem, k = ((|peak| / m) 2^-rem)^(1/r) 2^-q, exact but for the root, and
    representable whenever k is."""
    value, at = coarse.peaks([QUANTITY_ORDER[q] for q in limits])
    best, binding = 0.0, None
    for peak, instant, (quantity, values) in zip(np.abs(value), at, limits.items()):
        r = QUANTITY_ORDER[quantity]
        mantissa, exponent = np.frexp(values)
        quotient, remainder = np.divmod(exponent + r * units.time_exponent - units.position_exponents, r)
        with np.errstate(over="ignore"):
            k = np.ldexp((peak / mantissa * np.ldexp(1.0, -remainder)) ** (1.0 / r), -quotient)
        j = int(np.argmax(k))
        if k[j] > best:
            best, binding = float(k[j]), (j, quantity, float(units.start_time + np.ldexp(instant[j], units.time_exponent)))
    return best, binding
