"""Exact analysis of a trajectory: peaks, the limit check and uniform time scaling."""
from __future__ import annotations

import numpy as np

from .errors import SolverFailure
from .qp import LIMIT_TOLERANCE, QUANTITY_ORDER
from .trajectory import PiecewisePolynomial

OVERFLOW_MESSAGE = "the result overflows floating point (non-finite numbers); rescale the units of times or positions"


def require_finite(trajectory: PiecewisePolynomial) -> None:
    """Raise SolverFailure when a planned motion's derivatives overflow floating point (extreme units,
    e.g. positions of 1e9 over 1e-200 s), before min-time or a plot works on NaN and infinities."""
    with np.errstate(over="ignore", invalid="ignore"):
        finite = bool(np.isfinite(trajectory.derivative_stack()).all())
    if not finite:
        raise SolverFailure(OVERFLOW_MESSAGE)


def peaks(trajectory: PiecewisePolynomial) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{quantity: (signed value (dof,), instant (dof,))} at max |velocity|, |acceleration|, |jerk|."""
    value, times = trajectory.peaks(tuple(QUANTITY_ORDER.values()))
    return {q: (value[i], times[i]) for i, q in enumerate(QUANTITY_ORDER)}


def limits_check(peak: dict, limits: dict[str, np.ndarray]) -> dict | None:
    """Every (joint, quantity) whose exact peak exceeds its limit, at its worst instant."""
    if not limits:
        return None
    violations = []
    for q, limit in limits.items():
        value, at = peak[q]
        for j in np.flatnonzero(np.abs(value) > limit * (1 + LIMIT_TOLERANCE)):
            violations.append({"joint": int(j), "quantity": q, "peak": float(value[j]), "limit": float(limit[j]), "time": float(at[j])})
    return {"satisfied": not violations, "violations": violations}


def scaling_factor(peak: dict, limits: dict[str, np.ndarray]) -> tuple[float, tuple[int, str, float] | None]:
    """Minimal uniform factor k = max_{j,r} (|peak_r| / limit_r)^(1/r) and the binding (joint, quantity, time)."""
    best, binding = 0.0, None
    for q, limit in limits.items():
        value, at = peak[q]
        k = (np.abs(value) / limit) ** (1.0 / QUANTITY_ORDER[q])
        j = int(np.argmax(k))
        if k[j] > best:
            best, binding = float(k[j]), (j, q, float(at[j]))
    return best, binding


def boundary_notes(trajectory: PiecewisePolynomial) -> list[str]:
    """Scaling divides boundary velocity by k and acceleration by k^2: say so where they are non-zero."""
    ends = trajectory.knot_states(3)[:, [0, -1]].transpose(1, 0, 2)  # (start/end, position/velocity/acceleration, dof)
    scale = max(1.0, float(np.abs(ends[:, 0]).max()))
    moving = np.abs(ends[:, 1:]) > 1e-9 * scale
    if not moving.any():
        return []
    notes = []
    for order, name in ((1, "velocity"), (2, "acceleration")):
        for index, end in enumerate(("start", "end")):
            joints = np.flatnonzero(moving[index, order - 1])
            if joints.size:
                power = "k" if order == 1 else "k^2"
                listed = ", ".join(f"joint {j}: {ends[index, order, j]:.6g}" for j in joints.tolist())
                notes.append(f"{end} {name} is non-zero ({listed}); uniform scaling divides it by {power}")
    return notes
