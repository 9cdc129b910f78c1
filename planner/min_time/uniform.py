"""Uniform time scaling (the baseline), and the exact limit helpers the other methods share.

t' = t0 + k (t - t0) divides the r-th derivative by k^r; the minimal feasible k comes from the exact
peaks (``planner.analysis.scaling_factor``). Stationary motions have no finite minimum: not_applicable.
"""
from __future__ import annotations

import numpy as np

from .. import analysis
from ..qp import QUANTITY_ORDER
from ..trajectory import PiecewisePolynomial


def segment_peaks(trajectory: PiecewisePolynomial, order: int) -> np.ndarray:
    """(m, dof) exact max |d^order q / dt^order| over each segment (ends and interior roots)."""
    candidates, _ = trajectory.segment_extremes(order)
    return np.abs(candidates).max(axis=2)


def segment_factors(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray]) -> np.ndarray:
    """(m,) per-segment uniform factor max_{joint, r} (peak_r / limit_r)^(1/r): > 1 means too fast there."""
    factor = np.zeros(trajectory.segment_count)
    for quantity, limit in limits.items():
        r = QUANTITY_ORDER[quantity]
        factor = np.maximum(factor, np.max((segment_peaks(trajectory, r) / limit) ** (1.0 / r), axis=1))
    return factor


def limit_ratio(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray]) -> float:
    """Worst exact peak / limit over joints and limited quantities (1.0 = exactly at a limit)."""
    value, _ = trajectory.peaks([QUANTITY_ORDER[q] for q in limits])
    return float(max(np.max(np.abs(v) / limit) for v, limit in zip(value, limits.values())))


def run(request, trajectory: PiecewisePolynomial) -> tuple[dict, PiecewisePolynomial | None]:
    """Entry {status, duration, factor, binding, max_limit_ratio} and the scaled trajectory (or None)."""
    limits = request.limit_arrays
    factor, binding = analysis.scaling_factor(analysis.peaks(trajectory), limits)
    if binding is None or factor <= 0:
        return {"status": "not_applicable", "message": "the planned motion is stationary: there is no minimum time to scale to"}, None
    if not np.isfinite(factor):
        return {"status": "failed", "message": "the uniform time-scaling factor overflows floating point; check the limits' units"}, None
    scaled = trajectory.scale_time(factor)
    if not np.all(np.isfinite(scaled.breaks)):
        return {"status": "failed", "message": f"time scaling by {factor:g} overflows the times; check the limits' units"}, None
    joint, quantity, at = binding
    entry = {
        "status": "ok",
        "duration": scaled.duration,
        "factor": factor,
        "binding": {"joint": joint, "quantity": quantity, "time": at, "scaled_time": float(trajectory.start_time + factor * (at - trajectory.start_time))},
        "max_limit_ratio": limit_ratio(scaled, limits),
        "notes": analysis.boundary_notes(trajectory),
    }
    return entry, scaled
