"""The one trajectory type: a piecewise polynomial in normalized time, for any number of joints.

Segment i spans [t_i, t_{i+1}] with duration h_i and is stored as ascending coefficients in
tau = (t - t_i) / h_i in [0, 1]. Normalized time keeps every segment well conditioned whatever the time
unit, and uniform time scaling only moves the breaks. Degrees may differ per segment (4-3-4): shorter
segments are zero-padded. Modelled on scipy ``PPoly`` (breaks + coefficient array, ``__call__(t, nu)``,
``derivative(nu)``; ``to_ppoly`` / ``from_ppoly`` convert) and Drake ``PiecewisePolynomial`` (``scale_time``,
``slice``).

Internally the derivatives are kept power-first, (power, order, segment, joint), so that Horner steps,
end values and the closed-form root formulas are whole-array operations over contiguous memory, every
segment and joint at once: the same few dozen numpy calls for 3 segments or for 70,000.
"""

from __future__ import annotations

import operator
from functools import lru_cache
from math import comb, factorial

import numpy as np

from .trajectory_kernels import knot_state_values, largest_linear_candidates, sampled_values

BASES = ("normalized", "local", "absolute")
END_SLACK = 1e-12  # times within END_SLACK * duration outside the ends count as inside (rounding of t)


class TimeOutOfRange(ValueError):
    """A time outside [start, end] of a trajectory that does not extrapolate (a caller's argument, hence a
    ValueError). time, start, end [s]; time is NaN when the offending time was NaN."""

    def __init__(self, time: float, start: float, end: float):
        self.time, self.start, self.end = time, start, end
        super().__init__(
            f"time {time!r} s is outside the trajectory's range [{start!r}, {end!r}] s (no extrapolation by "
            "default): evaluate inside the range, or pass extrapolate=True to continue the first/last "
            "segment's polynomial"
        )


class PiecewisePolynomial:
    """Joint trajectory q(t), t in [breaks[0], breaks[-1]].

    breaks: (m+1,) strictly increasing times [s].
    coefficients: (m, dof, n) ascending coefficients in normalized time tau, n = max degree + 1.
    degrees: (m,) degree of each segment (default n - 1 for all).
    extrapolate: the rule for times outside the breaks (default False).

    Evaluation: ``q(t, nu)`` is d^nu q / dt^nu [units/s^nu] with shape ``np.shape(t) + (dof,)``: (dof,) for a
    scalar t, (T, dof) for t of shape (T,). At an interior break the right segment's value is taken.

    Extrapolation: times within 1e-12 * duration of the ends count as inside. Beyond that, with
    ``extrapolate=False`` (the default) evaluation raises ``TimeOutOfRange`` (a ValueError naming the time
    and the range); with ``extrapolate=True`` the first/last segment's polynomial continues (scipy
    ``PPoly``'s default). The attribute sets the rule, and ``q(t, nu, extrapolate=...)`` overrides it per
    call. Raising is the default because a robot trajectory is a plan for [start, end] only: a time outside
    it is nearly always a caller's clock error, and a continued polynomial soon leaves the joint limits it
    was checked against, so it must be asked for by name.
    """

    def __init__(self, breaks, coefficients, degrees=None, extrapolate: bool = False):
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        m, _, n = self.coefficients.shape
        if self.breaks.shape != (m + 1,):
            raise ValueError(f"breaks must have {m + 1} entries for {m} segments, got {self.breaks.shape}")
        if extrapolate not in (False, True):
            raise ValueError(f"extrapolate must be False or True, got {extrapolate!r}")
        self.extrapolate = bool(extrapolate)
        self._degrees = None if degrees is None else np.asarray(degrees, dtype=int)
        self.intervals = self.breaks[1:] - self.breaks[:-1]
        self.start_time, self.end_time = float(self.breaks[0]), float(self.breaks[-1])  # [s]
        # what normalized time divides by: the intervals, or 1 for a motion of zero length (a standstill, one constant
        # segment: any span reads the same constant, and its derivatives are 0, not 0/0)
        self._spans = np.ones(m) if self.start_time == self.end_time else self.intervals
        self._stack: np.ndarray | None = None

    # ----- shape -----
    @property
    def degrees(self) -> np.ndarray:
        """(m,) degree of each segment."""
        if self._degrees is None:
            self._degrees = np.full(self.segment_count, self.coefficients.shape[2] - 1)
        return self._degrees

    @property
    def mixed_degrees(self) -> bool:
        """True when some segment's degree is below the padded one (4-3-4)."""
        return self._degrees is not None and bool((self._degrees < self.coefficients.shape[2] - 1).any())

    @property
    def segment_count(self) -> int:
        return self.coefficients.shape[0]

    @property
    def dof(self) -> int:
        return self.coefficients.shape[1]

    @property
    def duration(self) -> float:
        return self.end_time - self.start_time

    # ----- derivatives -----
    def _powers_first(self) -> np.ndarray:
        """(n, n, m, dof): [k, r] is the tau^k coefficient of d^r q / dt^r (units/s^r), zero for k > degree - r.

        Power first, so that Horner's steps and the gathers for sampling read contiguous blocks."""
        if self._stack is None:
            m, dof, n = self.coefficients.shape
            if self.coefficients.size <= 512:  # few coefficients: one gather and two products, [k, r] = c_(k+r) (k+r)!/k! / h^r
                shift, factors, powers = _derivative_tables(n)
                stack = self.coefficients.transpose(2, 0, 1).take(shift, axis=0)
                stack *= factors
                stack *= ((1.0 / self._spans) ** powers)[:, :, None]
            else:  # many: one differentiation at a time, each a product over contiguous (m, dof) blocks
                stack = np.zeros((n, n, m, dof))
                stack[:, 0] = self.coefficients.transpose(2, 0, 1)
                if n > 1:  # d/dt of sum c_k tau^k = sum k c_k tau^(k-1) / h
                    inverse_h = np.repeat(1.0 / self._spans, dof).reshape(m, dof)  # full, not broadcast: numpy's
                    factors = _ramp(n - 1)[:, None, None] * inverse_h  # inner loops then run over m * dof, not dof
                    for r in range(1, n):
                        np.multiply(stack[1 : n - r + 1, r - 1], factors[: n - r], out=stack[: n - r, r])
            self._stack = stack
        return self._stack

    def release_derivatives(self) -> None:
        """Free the cached derivative table (the largest array; rebuilt on the next evaluation)."""
        self._stack = None

    def derivative_stack(self) -> np.ndarray:
        """(n, n, m, dof): [r, k] is the tau^k coefficient of d^r q / dt^r (units/s^r), zero for k > degree - r."""
        return self._powers_first().transpose(1, 0, 2, 3)

    def derivative_coefficients(self, order: int) -> np.ndarray:
        """(m, dof, n) coefficients in tau of d^order q / dt^order (units/s^order), zero-padded."""
        stack = self._powers_first()
        if order >= stack.shape[0]:
            return np.zeros_like(self.coefficients)
        return stack[:, order].transpose(1, 2, 0)

    def locate(self, t, extrapolate: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and normalized time tau of each time t, flattened to (T,). Times outside the breaks
        raise TimeOutOfRange unless extrapolate (default: the attribute) is True."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.size and not (self.extrapolate if extrapolate is None else extrapolate):
            start, end = self.start_time, self.end_time
            slack = END_SLACK * (end - start)
            low, high = float(t.min()), float(t.max())  # NaN if any t is NaN: then neither test holds
            if not low >= start - slack:
                raise TimeOutOfRange(low, start, end)
            if not high <= end + slack:
                raise TimeOutOfRange(high, start, end)
        return self._locate(t)

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """locate for times (T,) known to lie within the breaks (up to rounding); outside, the first/last
        segment's tau falls outside [0, 1] (continuation)."""
        index = self.breaks[1:-1].searchsorted(t, side="right")  # the interior breaks: already in [0, m-1]
        return index, (t - self.breaks.take(index)) / self._spans.take(index)

    def __call__(self, t, nu: int = 0, extrapolate: bool | None = None) -> np.ndarray:
        """d^nu q/dt^nu at times t [units/s^nu]: shape np.shape(t) + (dof,), so (dof,) for a scalar t and
        (T, dof) for t of shape (T,). Outside the breaks: the class's extrapolation rule."""
        nu = operator.index(nu)
        if nu < 0:
            raise ValueError(f"nu (the derivative order) must be >= 0, got {nu}")
        values = self.evaluate_orders(t, nu + 1, extrapolate)[nu]
        return values if np.ndim(t) == 1 else values.reshape(np.shape(t) + (self.dof,))

    def evaluate_orders(self, t, orders: int, extrapolate: bool | None = None) -> np.ndarray:
        """(orders, T, dof): derivatives 0..orders-1 at times t (flattened to (T,)), with one segment lookup."""
        return self._evaluate(*self.locate(t, extrapolate), orders)

    def _evaluate(self, index: np.ndarray, tau: np.ndarray, orders: int) -> np.ndarray:
        """(orders, T, dof): derivatives 0..orders-1 in segments index (T,) at normalized times tau (T,)."""
        stack = self._powers_first()
        n = stack.shape[0]
        # take, not fancy indexing: its result is C-ordered (n, orders, T, dof), so Horner reads contiguous blocks
        values = horner(stack[:, : min(orders, n)].take(index, axis=2), tau[:, None])  # -> (orders, T, dof)
        if orders > n:  # derivatives above the degree are zero
            values = np.concatenate([values, np.zeros((orders - n,) + values.shape[1:])])
        return values

    def sample(self, times: np.ndarray, orders: int) -> np.ndarray:
        """evaluate_orders for sample times (T,) made within the breaks (the range check is skipped): every response's
        samples, in one compiled pass (sampled_values: the same operations as _locate and _evaluate)."""
        stack = self._powers_first()
        out = np.zeros((orders, times.size, self.dof))  # derivatives above the degree stay zero
        sampled_values(stack, self.breaks, self._spans, np.ascontiguousarray(times, dtype=float), out)
        return out

    def knot_states(self, orders: int) -> np.ndarray:
        """(orders, m+1, dof): derivatives 0..orders-1 at every break (right segment; the last from the left)."""
        states = np.zeros((orders, self.segment_count + 1, self.dof))  # derivatives above the degree stay zero
        knot_state_values(self._powers_first(), states)
        return states

    def knot_values(self, derivative: int) -> np.ndarray:
        """(m+1, dof) value of the derivative at every break (right segment, last break from the left)."""
        return self.knot_states(derivative + 1)[derivative]

    # ----- exact extremes -----
    def peaks(self, orders=(1, 2, 3)) -> tuple[np.ndarray, np.ndarray]:
        """Signed value at max |d^r q/dt^r| per joint and its instant, for each r in orders: two (R, dof) arrays.

        Exact: the candidates are the segment ends and the real roots in [0, 1] of derivative r + 1, found
        for all segments and joints at once in closed form (companion eigenvalues for small batches of
        cubics and above degree 3). Ties go to the earliest segment.
        """
        orders = tuple(orders)
        if len(orders) > 1 and self.coefficients.size > 16384:  # large: separate passes beat a padded one
            parts = [self.peaks((r,)) for r in orders]
            return np.concatenate([v for v, _ in parts]), np.concatenate([t for _, t in parts])
        n = self._powers_first().shape[0]
        if n - 3 <= min(orders) and max(orders) < n:  # every root a linear one: a cubic's velocity, acceleration, jerk
            # a cubic spline's peaks on every plan: the candidates, their values and the choice in one compiled pass, the
            # same operations as the numpy path's (numpy's per-call cost dominates at a few segments and joints)
            value, times = np.empty((len(orders), self.dof)), np.empty((len(orders), self.dof))
            largest_linear_candidates(self._stack, _order_array(orders), max(1, n - min(orders)), self.breaks, self.intervals, value, times)
            return value, times
        values, tau = self._candidates(orders)
        return _largest_candidates(values, tau, self.breaks, self.intervals)

    def segment_extremes(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Candidate values of d^order q/dt^order in every segment and their tau: two (m, dof, k) arrays.

        The candidates are tau = 0, 1 and the real roots in [0, 1] of the next derivative (missing roots
        repeat an end), so max |value| over k is the segment's exact extreme."""
        values, tau = self._candidates((order,))
        return values[0].transpose(1, 2, 0), tau[0].transpose(1, 2, 0)

    def _candidates(self, orders: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(R, k, m, dof) candidate values of d^r q/dt^r for each r in orders, and their tau (_candidate_tau).

        The orders share one padded evaluation: the coefficients of the widest derivative asked for, zero above each
        derivative's degree (padding repeats tau = 0)."""
        stack = self._powers_first()
        n = stack.shape[0]
        m, dof = self.segment_count, self.dof
        width = max(1, n - min(orders))  # coefficients of the widest derivative asked for
        if max(orders) < n:
            p = stack[:width].take(orders, axis=1)  # (width, R, m, dof); zero above each derivative's degree
        else:  # derivatives above the degree are identically zero
            p = np.zeros((width, len(orders), m, dof))
            for i, r in enumerate(orders):
                if r < n:
                    p[:, i] = stack[:width, r]
        tau = self._candidate_tau(orders)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            values = horner(p[:, :, None], tau)  # (width, R, 1, m, dof) at (R, k, m, dof)
        return values, tau

    def _candidate_tau(self, orders: tuple) -> np.ndarray:
        """(R, k, m, dof) the candidate tau of d^r q/dt^r for each r in orders: 0, 1 and the real roots in [0, 1] of the
        next derivative (a missing root repeats an end, padding repeats 0), per order from a formula for its exact degree."""
        stack = self._powers_first()
        n = stack.shape[0]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            roots = [
                _unit_roots(stack[: n - r - 1, r + 1], missing=0.0) if n - r > 2 else None for r in orders
            ]  # derivative r + 1 has the roots (in tau) of d/dtau of derivative r
        k = 2 + max((0 if x is None else x.shape[0]) for x in roots)
        tau = np.zeros((len(orders), k, self.segment_count, self.dof))
        tau[:, 1] = 1.0
        for i, x in enumerate(roots):
            if x is not None:
                tau[i, 2 : 2 + x.shape[0]] = x
        return tau

    def peak(self, derivative: int) -> tuple[np.ndarray, np.ndarray]:
        """Signed value at max |d^derivative q/dt^derivative| per joint and its instant: two (dof,) arrays."""
        value, times = self.peaks((derivative,))
        return value[0], times[0]

    # ----- transformations -----
    def scale_time(self, factor: float) -> PiecewisePolynomial:
        """Uniformly scaled copy: t' = t0 + factor (t - t0); q'(t') = q(t), so d^r q' = d^r q / factor^r."""
        breaks = self.breaks[0] + factor * (self.breaks - self.breaks[0])
        scaled = PiecewisePolynomial(breaks, self.coefficients, self._degrees, self.extrapolate)
        if self._stack is not None:  # the same tau polynomials, divided by factor^r
            scaled._stack = self._stack * (1.0 / factor) ** np.arange(self._stack.shape[1])[:, None, None]
        return scaled

    def coefficients_in(self, basis: str) -> np.ndarray:
        """(m, dof, n) ascending coefficients in 'normalized' tau, 'local' (t - t_i) or 'absolute' t."""
        c = self.coefficients
        if basis == "normalized":
            return c
        n = c.shape[2]
        local = c / self._spans[:, None, None] ** _indices(n)
        if basis == "local":
            return local
        if basis != "absolute":
            raise ValueError(f"basis must be one of {BASES}, got {basis!r}")
        # sum_k l_k (t - s)^k = sum_j [sum_{k>=j} C(k, j) (-s)^(k-j) l_k] t^j
        binom = np.array([[comb(k, j) for k in range(n)] for j in range(n)], dtype=float)  # [j, k]
        power = np.arange(n)[None, :] - np.arange(n)[:, None]  # k - j
        shift = -self.breaks[:-1][:, None, None]
        transform = binom[None] * np.where(power >= 0, shift ** np.maximum(power, 0), 0.0)  # (m, j, k)
        return np.einsum("mjk,mdk->mdj", transform, local)

    def derivative(self, nu: int = 1) -> PiecewisePolynomial:
        """d^nu q / dt^nu [units/s^nu] as a trajectory: the same breaks and rule, each degree lowered by nu
        (at least 0). Its coefficients are the internal derivative table's, so its values (and its own
        derivatives) are bit for bit the ones this trajectory gives for order nu (and above)."""
        nu = operator.index(nu)
        if nu < 0:
            raise ValueError(f"nu (the derivative order) must be >= 0, got {nu}")
        stack = self._powers_first()
        n = stack.shape[0]
        width = max(n - nu, 1)
        if nu < n:  # [k, r] of the derivative is [k, nu + r] here: k + nu + r < n holds every non-zero entry
            derived = np.ascontiguousarray(stack[:width, nu : nu + width])
        else:
            derived = np.zeros((1, 1, self.segment_count, self.dof))
        degrees = None if self._degrees is None else np.maximum(self._degrees - nu, 0)
        result = PiecewisePolynomial(self.breaks, derived[:, 0].transpose(1, 2, 0).copy(), degrees, self.extrapolate)
        result._stack = derived
        return result

    def slice(self, t0: float, t1: float) -> PiecewisePolynomial:
        """The trajectory on [t0, t1] [s], t0 < t1 inside the breaks (up to 1e-12 * duration): breaks t0, the
        interior breaks between them, t1. Segments cut at t0 or t1 are re-expressed exactly in their new
        normalized time by tau = a + (b - a) tau' (a Taylor shift, then a scaling); whole segments keep
        their coefficients. An interior break within 1e-12 * duration of t0 or t1 is merged into the end. At a
        t1 that is an interior break the slice gives the left segment's value (the original the right's)."""
        t0, t1 = float(t0), float(t1)
        start, end = self.start_time, self.end_time
        slack = END_SLACK * (end - start)
        if not t0 < t1:
            raise ValueError(f"slice needs t0 < t1, got t0 = {t0!r}, t1 = {t1!r}")
        for t in (t0, t1):
            if not start - slack <= t <= end + slack:
                raise TimeOutOfRange(t, start, end)
        inner = self.breaks[1:-1]
        inner = inner[(inner > t0 + slack) & (inner < t1 - slack)]
        breaks = np.concatenate([[t0], inner, [t1]])
        segment = self.breaks[1:-1].searchsorted(0.5 * (breaks[:-1] + breaks[1:]), side="right")
        h = self.intervals[segment]
        offset = (breaks[:-1] - self.breaks[segment]) / h  # a: the old tau at each new segment's start
        length = (breaks[1:] - breaks[:-1]) / h  # b - a
        coefficients = _taylor_shift(self.coefficients[segment], offset)
        coefficients *= length[:, None, None] ** _indices(coefficients.shape[2])
        degrees = None if self._degrees is None else self._degrees[segment]
        return PiecewisePolynomial(breaks, coefficients, degrees, self.extrapolate)

    # ----- scipy -----
    def to_ppoly(self):
        """The same function as a scipy ``PPoly``: c of shape (n, m, dof), c[k, i] the coefficient of
        (t - t_i)^(n-1-k) (local time, descending), the same breaks and extrapolation rule."""
        from scipy.interpolate import PPoly

        local = self.coefficients_in("local")  # (m, dof, n), ascending in t - t_i
        return PPoly(np.ascontiguousarray(local.transpose(2, 0, 1)[::-1]), self.breaks.copy(), extrapolate=self.extrapolate)

    @classmethod
    def from_ppoly(cls, ppoly, extrapolate: bool | None = None) -> PiecewisePolynomial:
        """A scipy ``PPoly`` (or CubicSpline, Akima1DInterpolator, ...) with c of shape (k, m) (one joint) or
        (k, m, dof) and increasing breaks, as a trajectory of degree k - 1. extrapolate: default the PPoly's
        own (True or False; 'periodic' is not supported)."""
        from scipy.interpolate import PPoly

        if not isinstance(ppoly, PPoly):
            raise TypeError(
                f"from_ppoly needs a scipy.interpolate.PPoly, got {type(ppoly).__name__} (convert a BPoly with PPoly.from_bernstein_basis)"
            )
        c = np.asarray(ppoly.c)
        if np.iscomplexobj(c):
            raise ValueError("from_ppoly needs real coefficients, got complex ones")
        if c.ndim == 2:
            c = c[:, :, None]
        if c.ndim != 3:
            raise ValueError(f"from_ppoly needs c of shape (k, m) or (k, m, dof), got {np.shape(ppoly.c)}")
        breaks = np.array(ppoly.x, dtype=float)
        intervals = breaks[1:] - breaks[:-1]
        if not np.all(intervals > 0):
            raise ValueError("from_ppoly needs strictly increasing breaks (x); reverse a decreasing PPoly first")
        if extrapolate is None:
            extrapolate = ppoly.extrapolate
        if extrapolate not in (False, True):
            raise ValueError(f"extrapolate must be False or True, got {extrapolate!r} (periodic extrapolation is not supported)")
        local = c[::-1].transpose(1, 2, 0).astype(float)  # (m, dof, k), ascending in t - t_i
        return cls(breaks, local * intervals[:, None, None] ** _indices(c.shape[0]), extrapolate=bool(extrapolate))

    def __repr__(self) -> str:
        degrees = [int(d) for d in self.degrees]
        if len(set(degrees)) <= 1:
            degree = f"degree={degrees[0] if degrees else self.coefficients.shape[2] - 1}"
        else:
            shown = degrees if len(degrees) <= 8 else degrees[:4] + ["..."] + degrees[-2:]
            degree = "degrees=" + "-".join(map(str, shown))
        rule = ", extrapolate=True" if self.extrapolate else ""
        return f"PiecewisePolynomial(segments={self.segment_count}, dof={self.dof}, {degree}, t=[{self.start_time:.6g}, {self.end_time:.6g}]{rule})"


def _largest_candidates(values: np.ndarray, tau: np.ndarray, breaks: np.ndarray, intervals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per order and joint the candidate of largest |value| (values, tau (R, k, m, dof)), segment-major (ties go to the
    earliest segment): its signed value and its instant breaks[s] + tau h_s [s], two (R, dof) arrays."""
    count, k, m, dof = values.shape
    best = np.abs(values).transpose(0, 2, 1, 3).reshape(count, m * k, dof).argmax(axis=1)  # segment-major: earliest first
    segment, slot = np.divmod(best, k)  # (R, dof)
    index = slot * (m * dof)  # flat places in (R, k, m, dof): take is cheaper than fancy indexing
    index += segment * dof
    index += _offsets(count, k * m * dof, dof)
    times = tau.take(index)
    times *= intervals.take(segment)
    times += breaks.take(segment)
    return values.take(index), times


@lru_cache(maxsize=64)
def _order_array(orders: tuple) -> np.ndarray:
    """The orders as an int array (read-only, shared)."""
    array = np.array(orders, dtype=np.int64)
    array.flags.writeable = False
    return array


@lru_cache(maxsize=16)
def _derivative_tables(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For n coefficients: the (n, n) index k + r (clipped), the (n, n, 1, 1) factors (k+r)!/k! (0 where
    k + r >= n) and the (n, 1) powers r, of [k, r] = c_(k+r) (k+r)!/k! / h^r."""
    k, r = np.arange(n)[:, None], np.arange(n)[None, :]
    factors = np.array([[factorial(a + b) // factorial(a) if a + b < n else 0 for b in range(n)] for a in range(n)], dtype=float)
    tables = (np.minimum(k + r, n - 1), factors[:, :, None, None], np.arange(float(n))[:, None])
    for table in tables:
        table.flags.writeable = False
    return tables


@lru_cache(maxsize=64)
def _offsets(count: int, stride: int, dof: int) -> np.ndarray:
    """(count, dof) flat offsets r * stride + j."""
    offsets = np.arange(count)[:, None] * stride + np.arange(dof)
    offsets.flags.writeable = False
    return offsets


@lru_cache(maxsize=16)
def _ramp(count: int) -> np.ndarray:
    """[1, 2, ..., count]: the factors of one differentiation of ascending coefficients."""
    ramp = np.arange(1.0, count + 1.0)
    ramp.flags.writeable = False
    return ramp


def _taylor_shift(c: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """Ascending coefficients of p(shift + x) for polynomials p with ascending coefficients c (P, dof, n) and
    shifts (P,): (P, dof, n), by repeated synthetic division (Ruffini-Horner), so the constant term is
    Horner's value p(shift) to the bit; a zero shift returns c unchanged."""
    out = np.array(c, dtype=float)
    n = out.shape[2]
    a = np.asarray(shift, dtype=float)[:, None]
    for i in range(n - 1):
        for k in range(n - 2, i - 1, -1):
            out[:, :, k] += a * out[:, :, k + 1]
    return out


def horner(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Evaluate ascending coefficients c (n, ...) at x, broadcast against c's trailing axes."""
    n = c.shape[0]
    if n == 1:
        return c[0] + np.zeros_like(x)
    result = c[-1] * x
    if x.shape != result.shape and result.size > 1024:  # in-place steps against a broadcast x run slow inner loops
        x, full = np.empty_like(result), x
        x[...] = full
    for k in range(n - 2, 0, -1):
        result += c[k]
        result *= x
    result += c[0]
    return result


def unit_interval_roots(polys: np.ndarray) -> np.ndarray:
    """Real roots in [0, 1] of each row of ascending coefficients (R, n): returns (R, n-1), NaN-padded.

    A row whose leading coefficient is below 1e-13 of its largest is treated as one degree lower. Near-real
    roots of a nearly double root are kept by their real part: that can only add candidates, never lose
    a peak."""
    polys = np.asarray(polys, dtype=float)
    if polys.shape[1] < 2:
        return np.full((polys.shape[0], 1), np.nan)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return _unit_roots(np.ascontiguousarray(polys.T), missing=np.nan).T


def _unit_roots(c: np.ndarray, missing: float) -> np.ndarray:
    """Real roots in [0, 1] of the polynomials with ascending coefficients c (d+1, ...): (d, ...).

    Closed forms up to degree 2, and for degree 3 in batches of 64 or more; batched companion-matrix
    eigenvalues otherwise (numpy's per-call cost makes them cheaper for few cubics). Roots outside [0, 1] (and absent
    ones) are `missing`; with missing = 0.0 (candidates for extremes) they move to the nearer end instead. A polynomial whose leading coefficient vanishes drops a degree: the linear and
    quadratic formulas do that by themselves (the root at infinity falls outside [0, 1]), the cubic and
    the eigenvalues hand such rows down explicitly. Extra candidates are harmless to a caller looking for
    extremes: where a double root is near, its real part is kept."""
    d = c.shape[0] - 1
    if d == 1:
        roots = np.negative(c[0] / c[1])[None]
    elif d == 2:
        roots = _quadratic_roots(c[0], c[1], c[2])
    elif d == 3 and c[0].size >= 64:  # the closed form wins on large batches, eigenvalues on small ones
        small = np.abs(c[3]) <= 1e-13 * np.abs(c).max(axis=0)
        roots = _cubic_roots(c[0], c[1], c[2], c[3])
        if small.any():  # nearly quadratic: the monic form would blow up
            roots[:2, small] = _quadratic_roots(c[0][small], c[1][small], c[2][small])
            roots[2, small] = np.nan
    else:  # companion-matrix eigenvalues
        rows = c.reshape(d + 1, -1)
        small = np.abs(rows[d]) <= 1e-13 * np.abs(rows).max(axis=0)
        if small.any():
            roots = np.full((d, rows.shape[1]), np.nan)
            roots[: d - 1, small] = _unit_roots(rows[:d, small], np.nan)
            big = ~small
            if big.any():
                roots[:, big] = _eigenvalue_roots(rows[:, big])
        else:
            roots = _eigenvalue_roots(rows)
        roots = roots.reshape((d,) + c.shape[1:])
    if missing == 0.0:  # candidates for extremes: a root outside [0, 1] (or NaN, absent) moves to an end, adding nothing
        return np.fmax(np.fmin(roots, 1.0), 0.0)  # fmin/fmax take the number where the other is NaN
    inside = (roots >= -1e-12) & (roots <= 1 + 1e-12)
    return np.where(inside, np.minimum(np.maximum(roots, 0.0), 1.0), missing)


def _eigenvalue_roots(rows: np.ndarray) -> np.ndarray:
    """(d, R) roots of the polynomials with ascending coefficients rows (d+1, R), leading ones non-zero:
    eigenvalues of the companion matrices, real parts of the (nearly) real ones, NaN for the others."""
    d = rows.shape[0] - 1
    companion = np.zeros((rows.shape[1], d, d))
    companion[:, 1:, :-1] = _identity(d - 1)
    companion[:, :, -1] = (rows[:d] / -rows[d]).T
    eig = np.linalg.eigvals(companion).T
    real = eig.real
    return np.where(np.abs(eig.imag) <= 1e-7 * (1.0 + np.abs(real)), real, np.nan)


@lru_cache(maxsize=8)
def _identity(size: int) -> np.ndarray:
    identity = np.eye(size)
    identity.flags.writeable = False
    return identity


def _quadratic_roots(c0, c1, c2) -> np.ndarray:
    """(2, ...) real roots of c0 + c1 x + c2 x^2 by the cancellation-free formula, NaN where complex; a
    discriminant negative only by rounding counts as 0 (a double root), and c2 = 0 leaves the linear root
    -c0/c1 (the other one at infinity). Each polynomial is first scaled by a power of two (exact: the roots
    keep every bit) to a largest coefficient in [0.5, 1), so that the squares neither underflow nor overflow
    in tiny or huge units."""
    _, exponent = np.frexp(np.maximum(np.maximum(np.abs(c0), np.abs(c1)), np.abs(c2)))
    c0, c1, c2 = np.ldexp(c0, -exponent), np.ldexp(c1, -exponent), np.ldexp(c2, -exponent)
    square, product = c1 * c1, 4.0 * c2 * c0
    disc = square - product
    root = np.sqrt(np.maximum(disc, 0.0))
    q = -0.5 * (c1 + np.copysign(root, c1))
    q = np.where(disc >= -1e-12 * (square + np.abs(product)), q, np.nan)
    return np.stack([q / c2, c0 / q])


def _cubic_roots(c0, c1, c2, c3) -> np.ndarray:
    """(3, ...) real roots of c0 + c1 x + c2 x^2 + c3 x^3 (c3 != 0), NaN-padded: the trigonometric form for
    three real roots, Cardano for one (plus the real part of a nearly real complex pair, so a nearly
    double root is never lost), then two Newton steps on the original cubic."""
    a, b, e = c2 / c3, c1 / c3, c0 / c3
    shift = a / 3.0
    p = b - a * shift
    q = 2.0 * shift**3 - b * shift + e
    disc = (0.5 * q) ** 2 + (p / 3.0) ** 3
    three = disc <= 0
    # three real roots: 2 r cos((phi + 2 pi k) / 3) - shift
    r = np.sqrt(np.maximum(-p / 3.0, 0.0))
    cos_arg = np.where(r > 0, -q / (2.0 * np.where(r > 0, r, 1.0) ** 3), 1.0)
    phi = np.arccos(np.clip(cos_arg, -1.0, 1.0))
    trig = 2.0 * r * np.cos((phi + _THIRDS.reshape((3,) + (1,) * phi.ndim)) / 3.0) - shift
    # one real root (Cardano), and the complex pair's real part where the pair is nearly real
    u = np.cbrt(-0.5 * q - np.copysign(np.sqrt(np.maximum(disc, 0.0)), q))
    v = np.where(u != 0, -p / (3.0 * np.where(u != 0, u, 1.0)), 0.0)
    pair = -0.5 * (u + v) - shift
    near = 0.8660254037844386 * np.abs(u - v) <= 1e-7 * (1.0 + np.abs(pair))
    x = np.where(three, trig, np.stack([u + v - shift, np.where(near, pair, np.nan), np.full_like(pair, np.nan)]))
    f = ((x + a) * x + b) * x + e
    for _ in range(2):  # Newton on the monic cubic, a step kept only where it shrinks |f| (safe at double roots)
        slope = (3.0 * x + 2.0 * a) * x + b
        trial = x - f / np.where(slope != 0, slope, np.inf)
        f_trial = ((trial + a) * trial + b) * trial + e
        better = np.abs(f_trial) < np.abs(f)
        x, f = np.where(better, trial, x), np.where(better, f_trial, f)
    return x


_THIRDS = np.array([0.0, 2.0 * np.pi, 4.0 * np.pi])
_ARANGE = np.arange(64)


def _indices(count: int) -> np.ndarray:
    """np.arange(count), without the call for small counts."""
    return _ARANGE[:count] if count <= _ARANGE.size else np.arange(count)
