"""The one trajectory type: a piecewise polynomial in normalized time, for any number of joints.

Segment i spans [t_i, t_{i+1}] with duration h_i and is stored as ascending coefficients in
tau = (t - t_i) / h_i in [0, 1]. Normalized time keeps every segment well conditioned whatever the time
unit, and uniform time scaling only moves the breaks. Degrees may differ per segment (4-3-4): shorter
segments are zero-padded. Modelled on scipy ``PPoly`` (breaks + coefficient array, ``__call__(t, nu)``)
and Drake ``PiecewisePolynomial`` (``scale_time``).
"""
from __future__ import annotations

from math import comb, factorial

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
        self._derivatives: dict[int, np.ndarray] = {}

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
    def derivative_coefficients(self, order: int) -> np.ndarray:
        """(m, dof, n) coefficients in tau of d^order q / dt^order (units/s^order), zero-padded."""
        cached = self._derivatives.get(order)
        if cached is not None:
            return cached
        c = self.coefficients
        n = c.shape[2]
        out = np.zeros_like(c)
        if order < n:
            k = np.arange(order, n)
            falling = np.array([factorial(int(i)) // factorial(int(i) - order) for i in k], dtype=float)
            out[:, :, : n - order] = c[:, :, order:] * falling / self.intervals[:, None, None] ** order
        self._derivatives[order] = out
        return out

    def __call__(self, t, derivative: int = 0) -> np.ndarray:
        """d^derivative q/dt^derivative at times t (T,): returns (T, dof). Times outside the breaks raise."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = self.duration
        if t.size and (t.min() < self.breaks[0] - 1e-12 * span or t.max() > self.breaks[-1] + 1e-12 * span):
            raise ValueError(f"times must lie in [{self.start_time}, {self.end_time}]; no extrapolation")
        index = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.segment_count - 1)
        tau = (t - self.breaks[index]) / self.intervals[index]
        return horner(self.derivative_coefficients(derivative)[index], tau[:, None])

    def knot_values(self, derivative: int) -> np.ndarray:
        """(m+1, dof) value of the derivative at every break (right segment, last break from the left)."""
        d = self.derivative_coefficients(derivative)
        return np.concatenate([d[:, :, 0], d[-1:, :, :].sum(axis=2)], axis=0)

    # ----- exact extremes -----
    def peak(self, derivative: int) -> tuple[np.ndarray, np.ndarray]:
        """Signed value at max |d^derivative q/dt^derivative| per joint, and its instant: two (dof,) arrays.

        Exact: candidates are the segment ends and the real roots in [0, 1] of the next derivative.
        Ties go to the earliest instant.
        """
        p = self.derivative_coefficients(derivative)
        m, dof, n = p.shape
        rows = p.reshape(m * dof, n)
        slope = rows[:, 1:] * np.arange(1, n)
        candidates = np.concatenate([np.zeros((m * dof, 1)), np.ones((m * dof, 1)), unit_interval_roots(slope)], axis=1)
        candidates = np.where(np.isnan(candidates), 0.0, candidates)
        values = horner(rows[:, None, :], candidates)
        best = np.argmax(np.abs(values), axis=1)
        take = np.arange(m * dof)
        value = values[take, best].reshape(m, dof)
        tau = candidates[take, best].reshape(m, dof)
        segment = np.argmax(np.abs(value), axis=0)
        joints = np.arange(dof)
        times = self.breaks[segment] + tau[segment, joints] * self.intervals[segment]
        return value[segment, joints], times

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


def horner(coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Evaluate ascending coefficients (..., n) at x broadcast against (...)."""
    result = np.broadcast_to(coefficients[..., -1], np.broadcast_shapes(coefficients.shape[:-1], x.shape)).copy()
    for k in range(coefficients.shape[-1] - 2, -1, -1):
        result *= x
        result += coefficients[..., k]
    return result


def unit_interval_roots(polys: np.ndarray) -> np.ndarray:
    """Real roots in [0, 1] of each row of ascending coefficients (R, n): returns (R, n-1), NaN-padded.

    Closed form up to degree 2; batched companion-matrix eigenvalues above, grouped by effective degree
    (leading coefficients below 1e-13 of the row's largest are treated as zero). Near-real roots of a
    nearly double root are kept by their real part, which can only add candidates, never lose a peak.
    """
    rows, n = polys.shape
    out = np.full((rows, max(n - 1, 1)), np.nan)
    if n < 2:
        return out
    scale = np.max(np.abs(polys), axis=1, keepdims=True)
    significant = np.abs(polys) > 1e-13 * scale
    degree = np.where(significant.any(axis=1), n - 1 - np.argmax(significant[:, ::-1], axis=1), 0)
    for d in np.unique(degree):
        if d == 0:
            continue
        idx = np.flatnonzero(degree == d)
        c = polys[idx, : d + 1]
        if d == 1:
            out[idx, 0] = -c[:, 0] / c[:, 1]
        elif d == 2:
            c0, c1, c2 = c[:, 0], c[:, 1], c[:, 2]
            disc = c1 * c1 - 4.0 * c2 * c0
            real = disc >= -1e-12 * (c1 * c1 + np.abs(4.0 * c2 * c0))
            root = np.sqrt(np.maximum(disc, 0.0))
            q = -0.5 * (c1 + np.where(c1 >= 0, root, -root))
            with np.errstate(divide="ignore", invalid="ignore"):
                r1 = np.where(real, q / c2, np.nan)
                r2 = np.where(real & (q != 0), c0 / np.where(q != 0, q, 1.0), np.nan)
            out[idx, 0], out[idx, 1] = r1, r2
        else:
            companion = np.zeros((idx.size, d, d))
            companion[:, 1:, :-1] = np.eye(d - 1)
            companion[:, :, -1] = -c[:, :d] / c[:, d : d + 1]
            eig = np.linalg.eigvals(companion)
            near_real = np.abs(eig.imag) <= 1e-7 * (1.0 + np.abs(eig.real))
            out[idx, :d] = np.where(near_real, eig.real, np.nan)
    tol = 1e-12
    out = np.where((out >= -tol) & (out <= 1 + tol), np.clip(out, 0.0, 1.0), np.nan)
    return out
