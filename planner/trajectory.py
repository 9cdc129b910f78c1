"""The one trajectory type: a piecewise polynomial in normalized time, for any number of joints.

Segment i spans [t_i, t_{i+1}] with duration h_i and is stored as ascending coefficients in
tau = (t - t_i) / h_i in [0, 1]. Normalized time keeps every segment well conditioned whatever the time
unit, and uniform time scaling only moves the breaks. Degrees may differ per segment (4-3-4): shorter
segments are zero-padded. Modelled on scipy ``PPoly`` (breaks + coefficient array, ``__call__(t, nu)``)
and Drake ``PiecewisePolynomial`` (``scale_time``).
"""
from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np

BASES = ("normalized", "local", "absolute")


class PiecewisePolynomial:
    """Joint trajectory q(t), t in [breaks[0], breaks[-1]].

    breaks: (m+1,) strictly increasing times [s].
    coefficients: (m, dof, n) ascending coefficients in normalized time tau, n = max degree + 1.
    degrees: (m,) degree of each segment (default n - 1 for all).
    """

    def __init__(self, breaks, coefficients, degrees=None):
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        m, _, n = self.coefficients.shape
        if self.breaks.shape != (m + 1,):
            raise ValueError(f"breaks must have {m + 1} entries for {m} segments, got {self.breaks.shape}")
        self.degrees = np.full(m, n - 1) if degrees is None else np.asarray(degrees, dtype=int)
        self.intervals = np.diff(self.breaks)
        self._stack: np.ndarray | None = None

    # ----- shape -----
    @property
    def segment_count(self) -> int:
        return self.coefficients.shape[0]

    @property
    def dof(self) -> int:
        return self.coefficients.shape[1]

    @property
    def start_time(self) -> float:
        return float(self.breaks[0])

    @property
    def end_time(self) -> float:
        return float(self.breaks[-1])

    @property
    def duration(self) -> float:
        return float(self.breaks[-1] - self.breaks[0])

    # ----- derivatives -----
    def derivative_stack(self) -> np.ndarray:
        """(n+1, m, dof, n) coefficients in tau of d^r q / dt^r for r = 0..n (units/s^r), zero-padded."""
        if self._stack is None:
            c = self.coefficients
            m, dof, n = c.shape
            stack = np.zeros((n + 1, m, dof, n))
            stack[0] = c
            inverse_h = (1.0 / self.intervals)[:, None, None]
            for r in range(1, n):  # d/dt of sum c_k tau^k = sum k c_k tau^(k-1) / h
                stack[r, :, :, : n - r] = stack[r - 1, :, :, 1 : n - r + 1] * _ramp(n - r) * inverse_h
            self._stack = stack
        return self._stack

    def derivative_coefficients(self, order: int) -> np.ndarray:
        """(m, dof, n) coefficients in tau of d^order q / dt^order (units/s^order), zero-padded."""
        stack = self.derivative_stack()
        return stack[order] if order < stack.shape[0] else np.zeros_like(self.coefficients)

    def locate(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Segment index and normalized time tau of each time t (T,). Times outside the breaks raise."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = self.duration
        if t.size and (t.min() < self.breaks[0] - 1e-12 * span or t.max() > self.breaks[-1] + 1e-12 * span):
            raise ValueError(f"times must lie in [{self.start_time}, {self.end_time}]; no extrapolation")
        index = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.segment_count - 1)
        return index, (t - self.breaks[index]) / self.intervals[index]

    def __call__(self, t, derivative: int = 0) -> np.ndarray:
        """d^derivative q/dt^derivative at times t (T,): returns (T, dof). Times outside the breaks raise."""
        index, tau = self.locate(t)
        return horner(self.derivative_coefficients(derivative)[index], tau[:, None])

    def evaluate_orders(self, t, orders: int) -> np.ndarray:
        """(orders, T, dof): derivatives 0..orders-1 at times t, with one segment lookup."""
        index, tau = self.locate(t)
        return horner(self.derivative_stack()[:orders, index], tau[None, :, None])

    def knot_states(self, orders: int) -> np.ndarray:
        """(orders, m+1, dof): derivatives 0..orders-1 at every break (right segment; the last from the left)."""
        stack = self.derivative_stack()[:orders]
        return np.concatenate([stack[:, :, :, 0], stack[:, -1:, :, :].sum(axis=3)], axis=1)

    def knot_values(self, derivative: int) -> np.ndarray:
        """(m+1, dof) value of the derivative at every break (right segment, last break from the left)."""
        return self.knot_states(derivative + 1)[derivative]

    # ----- exact extremes -----
    def peaks(self, orders=(1, 2, 3)) -> tuple[np.ndarray, np.ndarray]:
        """Signed value at max |d^r q/dt^r| per joint and its instant, for each r in orders: two (R, dof) arrays.

        Exact: candidates are the segment ends and the real roots in [0, 1] of derivative r + 1, found for
        all segments and joints at once. Ties go to the earliest instant.
        """
        m, dof, _ = self.coefficients.shape
        if m * dof <= 64:
            return self._peaks_batched(self.derivative_stack(), tuple(orders))
        values, times = np.zeros((len(orders), dof)), np.zeros((len(orders), dof))
        joints = np.arange(dof)
        for i, r in enumerate(orders):
            candidates, tau = self.segment_extremes(r)
            k = candidates.shape[2]
            best = np.argmax(np.abs(candidates).transpose(1, 0, 2).reshape(dof, m * k), axis=1)
            segment, slot = np.divmod(best, k)
            values[i] = candidates[segment, joints, slot]
            times[i] = self.breaks[segment] + tau[segment, joints, slot] * self.intervals[segment]
        return values, times

    def segment_extremes(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Candidate values of d^order q/dt^order in every segment and their tau: two (m, dof, k) arrays.

        The candidates are tau = 0, 1 and the real roots in [0, 1] of the next derivative (missing roots
        repeat tau = 0), so max |value| over k is the segment's exact extreme."""
        stack = self.derivative_stack()
        m, dof, n = self.coefficients.shape
        width = n - order  # coefficients of the derivative that can be non-zero
        if width <= 0:
            return np.zeros((m, dof, 1)), np.zeros((m, dof, 1))
        p = stack[order, :, :, :width]
        ends = np.stack([p[:, :, 0], p.sum(axis=2)], axis=2)  # (m, dof, 2): tau = 0, 1
        end_tau = np.tile([0.0, 1.0], (m, dof, 1))
        if width <= 2:
            return ends, end_tau
        roots = unit_interval_roots(stack[order + 1, :, :, : width - 1].reshape(-1, width - 1)).reshape(m, dof, -1)
        roots = np.where(np.isnan(roots), 0.0, roots)
        return np.concatenate([ends, horner(p[:, :, None, :], roots)], axis=2), np.concatenate([end_tau, roots], axis=2)

    def _peaks_batched(self, stack: np.ndarray, orders: tuple) -> tuple[np.ndarray, np.ndarray]:
        """peaks() for small trajectories: every order in one root finding and one evaluation (fewer calls)."""
        m, dof, n = self.coefficients.shape
        top = stack.shape[0] - 1
        index = np.asarray(orders)
        p = stack[np.minimum(index, top)].reshape(-1, n)  # (R*m*dof, n)
        q = stack[np.minimum(index + 1, top)].reshape(-1, n)[:, : max(n - 1, 1)]
        roots = unit_interval_roots(q)
        tau = np.concatenate([np.tile([0.0, 1.0], (p.shape[0], 1)), np.where(np.isnan(roots), 0.0, roots)], axis=1)
        candidates = horner(p[:, None, :], tau)  # (rows, k)
        k = tau.shape[1]
        shape = (len(orders), m, dof, k)
        flat = np.abs(candidates).reshape(shape).transpose(0, 2, 1, 3).reshape(len(orders), dof, m * k)
        best = np.argmax(flat, axis=2)
        segment, slot = np.divmod(best, k)
        rows = ((np.arange(len(orders))[:, None] * m + segment) * dof + np.arange(dof)[None, :])
        values = candidates[rows, slot]
        times = self.breaks[segment] + tau[rows, slot] * self.intervals[segment]
        values = np.where(index[:, None] <= top, values, 0.0)
        return values, times

    def peak(self, derivative: int) -> tuple[np.ndarray, np.ndarray]:
        """Signed value at max |d^derivative q/dt^derivative| per joint and its instant: two (dof,) arrays."""
        value, times = self.peaks((derivative,))
        return value[0], times[0]

    # ----- transformations -----
    def scale_time(self, factor: float) -> "PiecewisePolynomial":
        """Uniformly scaled copy: t' = t0 + factor (t - t0); q'(t') = q(t), so d^r q' = d^r q / factor^r."""
        breaks = self.breaks[0] + factor * (self.breaks - self.breaks[0])
        return PiecewisePolynomial(breaks, self.coefficients, self.degrees)

    def coefficients_in(self, basis: str) -> np.ndarray:
        """(m, dof, n) ascending coefficients in 'normalized' tau, 'local' (t - t_i) or 'absolute' t."""
        c = self.coefficients
        if basis == "normalized":
            return c
        n = c.shape[2]
        local = c / self.intervals[:, None, None] ** np.arange(n)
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


@lru_cache(maxsize=16)
def _ramp(count: int) -> np.ndarray:
    """[1, 2, ..., count]: the factors of one differentiation of ascending coefficients."""
    return np.arange(1.0, count + 1.0)


def horner(coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Evaluate ascending coefficients (..., n) at x broadcast against (...)."""
    result = coefficients[..., -1] + np.zeros_like(x)
    for k in range(coefficients.shape[-1] - 2, -1, -1):
        result *= x
        result += coefficients[..., k]
    return result


def unit_interval_roots(polys: np.ndarray) -> np.ndarray:
    """Real roots in [0, 1] of each row of ascending coefficients (R, n): returns (R, n-1), NaN-padded.

    Closed form up to degree 2 (and degree 3 in batches of 64 rows or more), batched companion-matrix
    eigenvalues otherwise. Rows whose leading coefficient is below 1e-13 of their largest are handed down
    one degree. Near-real roots of a nearly double root are kept by their real part: that can only add
    candidates, never lose a peak.
    """
    rows, n = polys.shape
    out = np.full((rows, max(n - 1, 1)), np.nan)
    top = n - 1
    while top > 0 and not polys[:, top].any():  # padding: start at the highest degree present
        top -= 1
    if top >= 1 and rows:
        scale = np.abs(polys).max(axis=1)
        _roots_of_degree(polys, scale, np.arange(rows), top, out)
        inside = (out >= -1e-12) & (out <= 1 + 1e-12)
        out = np.where(inside, np.clip(out, 0.0, 1.0), np.nan)
    return out


def _cubic_real_roots(c: np.ndarray) -> np.ndarray:
    """(k, 3) real roots of c0 + c1 x + c2 x^2 + c3 x^3 (rows of c, c3 != 0), NaN-padded: trigonometric
    form for three real roots, Cardano for one (plus the real part of a nearly real complex pair, so a
    nearly double root is never lost), then two Newton steps on the original cubic."""
    a, b, e = c[:, 2] / c[:, 3], c[:, 1] / c[:, 3], c[:, 0] / c[:, 3]
    shift = a / 3.0
    p = b - a * shift
    q = 2.0 * shift**3 - b * shift + e
    disc = (0.5 * q) ** 2 + (p / 3.0) ** 3
    roots = np.full((c.shape[0], 3), np.nan)
    three = disc <= 0
    if three.any():
        r = np.sqrt(np.maximum(-p[three] / 3.0, 0.0))
        cos_arg = np.where(r > 0, -q[three] / (2.0 * np.where(r > 0, r, 1.0) ** 3), 1.0)
        phi = np.arccos(np.clip(cos_arg, -1.0, 1.0))
        k = np.arange(3)[None, :]
        roots[three] = 2.0 * r[:, None] * np.cos((phi[:, None] + 2.0 * np.pi * k) / 3.0) - shift[three, None]
    one = ~three
    if one.any():
        qo, po = q[one], p[one]
        u = np.cbrt(-0.5 * qo - np.where(qo >= 0, 1.0, -1.0) * np.sqrt(disc[one]))
        v = np.where(u != 0, -po / (3.0 * np.where(u != 0, u, 1.0)), 0.0)
        roots[one, 0] = u + v - shift[one]
        pair = -0.5 * (u + v) - shift[one]  # the complex pair's real part, kept where the pair is nearly real
        roots[one, 1] = np.where(0.8660254037844386 * np.abs(u - v) <= 1e-7 * (1.0 + np.abs(pair)), pair, np.nan)
    x = roots
    f = ((x + a[:, None]) * x + b[:, None]) * x + e[:, None]
    for _ in range(2):  # Newton on the monic cubic, a step kept only where it shrinks |f| (safe at double roots)
        slope = (3.0 * x + 2.0 * a[:, None]) * x + b[:, None]
        trial = x - f / np.where(slope != 0, slope, np.inf)
        f_trial = ((trial + a[:, None]) * trial + b[:, None]) * trial + e[:, None]
        better = np.abs(f_trial) < np.abs(f)
        x, f = np.where(better, trial, x), np.where(better, f_trial, f)
    return x


def _roots_of_degree(polys, scale, idx, d, out):
    """Fill out[idx, :d] with the roots of polys[idx, :d+1], rows with a negligible leading term one degree down."""
    if d == 0 or idx.size == 0:
        return
    lead = polys[idx, d]
    small = np.abs(lead) <= 1e-13 * scale[idx]
    if small.any():
        _roots_of_degree(polys, scale, idx[small], d - 1, out)
        idx = idx[~small]
        if idx.size == 0:
            return
    c = polys[idx, : d + 1]
    if d == 1:
        out[idx, 0] = -c[:, 0] / c[:, 1]
    elif d == 2:
        c0, c1, c2 = c[:, 0], c[:, 1], c[:, 2]
        disc = c1 * c1 - 4.0 * c2 * c0
        real = disc >= -1e-12 * (c1 * c1 + np.abs(4.0 * c2 * c0))
        root = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (c1 + np.where(c1 >= 0, root, -root))
        safe_q = np.where(q != 0, q, 1.0)
        out[idx, 0] = np.where(real, q / c2, np.nan)
        out[idx, 1] = np.where(real & (q != 0), c0 / safe_q, np.nan)
    elif d == 3 and idx.size >= 64:  # the closed form wins on large batches, eigenvalues on small ones
        out[idx, :3] = _cubic_real_roots(c)
    else:
        companion = np.zeros((idx.size, d, d))
        companion[:, 1:, :-1] = np.eye(d - 1)
        companion[:, :, -1] = -c[:, :d] / c[:, d : d + 1]
        eig = np.linalg.eigvals(companion)
        near_real = np.abs(eig.imag) <= 1e-7 * (1.0 + np.abs(eig.real))
        out[idx, :d] = np.where(near_real, eig.real, np.nan)
