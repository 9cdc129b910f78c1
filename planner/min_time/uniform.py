"""Uniform time scaling (the baseline), and the exact limit helpers the other methods share.

t' = t0 + k (t - t0) divides the r-th derivative by k^r; the minimal feasible k = max (peak_r / limit_r)^(1/r)
comes from the exact peaks, taken in O(1) units where no peak underflows or overflows, as is the check of the
scaled plan (planner.min_time.normalization). Stationary motions have no finite minimum: not_applicable. A
planned motion outside its position bounds (limits.position, or the robot's) fails: scaling keeps positions.
"""

from __future__ import annotations

import sys

import numpy as np

from .. import analysis
from ..qp import QUANTITY_ORDER
from ..trajectory import PiecewisePolynomial
from .method import MethodContext, MethodResult, MinTimeMethod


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


NOT_BY_SCALING = "uniform time scaling does not change positions, so no factor brings the planned motion within its position bounds"


def run(context: MethodContext) -> MethodResult:
    """Entry {status, duration, factor, binding, max_limit_ratio, notes} and the scaled trajectory (or None).

    The factor and max_limit_ratio (the exact check of the scaled plan) come from exact peaks in the
    normalized units (``context.normalization``), where no peak underflows however small the given units are."""
    trajectory, normalization = context.trajectory, context.normalization
    factor, binding = normalization.uniform_factor, normalization.binding
    if binding is None:
        return MethodResult({"status": "not_applicable", "message": "the planned motion is stationary: there is no minimum time to scale to"})
    if not factor >= sys.float_info.min:
        return MethodResult(
            {"status": "failed", "message": f"the uniform time-scaling factor {factor:g} underflows floating point; check the limits' units"}
        )
    if not np.isfinite(factor):
        return MethodResult({"status": "failed", "message": "the uniform time-scaling factor overflows floating point; check the limits' units"})
    outside = analysis.position_check(trajectory, context.request.position_bounds)
    if outside:
        return MethodResult({"status": "failed", "message": f"{analysis.position_message(outside[0])}: {NOT_BY_SCALING}"})
    scaled = trajectory.scale_time(factor)
    if not np.all(np.isfinite(scaled.breaks)):
        return MethodResult({"status": "failed", "message": f"time scaling by {factor:g} overflows the times; check the limits' units"})
    joint, quantity, at = binding
    entry = {
        "status": "ok",
        "duration": scaled.duration,
        "factor": factor,
        "binding": {
            "joint": joint,
            "quantity": quantity,
            "time": at,
            "scaled_time": float(trajectory.start_time + factor * (at - trajectory.start_time)),
        },
        "max_limit_ratio": normalization.limit_ratio(normalization.motion(scaled)),
        "notes": analysis.boundary_notes(trajectory),
    }
    return MethodResult(entry, scaled)


METHOD = MinTimeMethod(
    "uniform_scaling",
    run,
    summary="the exact minimal uniform time factor of the planned motion (the baseline, always computed)",
    same_path=True,
    details=lambda entry: [f"factor {entry['factor']:.6g}"] if "factor" in entry else [],
    colour="#4d4d4d",
    line_style="--",
)
