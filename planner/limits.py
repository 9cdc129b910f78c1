"""Quantities and limits: the one place that names the limited quantities, their derivative orders, the limit
tolerance and how a peak compares with its limit.

A limit bounds |d^r q / dt^r| per joint, symmetric, in the caller's units per second^r. A peak meets its limit
when |peak| <= limit (1 + LIMIT_TOLERANCE): the analysis, the limit QP, uniform scaling, the min-time methods
and the CLI all decide with ``within`` / ``ratio`` here, so they never disagree.

Uniform time scaling t' = t0 + k (t - t0) divides derivative r by k^r, so the factor that brings a peak to
its limit is ratio^(1/r) (``scaling_factor``).

Positions are bounded by an interval per joint instead (``limits.position``: [min, max]): a position meets
it when min - slack <= q <= max + slack, slack = LIMIT_TOLERANCE * max(|min|, |max|, max |q|) over the finite
bounds (``position_within``); a robot's bound may be infinite on one side or both.
Scaling leaves positions unchanged, so no factor brings a position within its bounds.
"""

from __future__ import annotations

import numpy as np

QUANTITIES = ("velocity", "acceleration", "jerk")
"""The limited time derivatives, in order."""
QUANTITY_ORDER = {"velocity": 1, "acceleration": 2, "jerk": 3}
"""Derivative order r of each limited quantity."""
DERIVATIVE_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")
"""The name of each time derivative by its order, 0 to 4."""
LIMIT_TOLERANCE = 1e-9
"""Relative: a peak up to limit * (1 + LIMIT_TOLERANCE) meets the limit."""


def ratio(peak, limit):
    """|peak| / limit, elementwise (arrays or floats): 1.0 is exactly at the limit."""
    return np.abs(peak) / limit


def within(peak, limit) -> np.ndarray:
    """True where |peak| meets the limit within LIMIT_TOLERANCE (elementwise; NaN is never within)."""
    return np.abs(peak) <= limit * (1 + LIMIT_TOLERANCE)


def ratio_within(worst_ratio: float) -> bool:
    """True when a worst |peak| / limit ratio meets its limit (NaN never does)."""
    return worst_ratio <= 1 + LIMIT_TOLERANCE


def scaling_factor(peak_ratio, quantity: str):
    """The uniform time factor k that brings a peak with this |peak| / limit ratio exactly to its limit:
    ratio^(1/r) for the quantity's derivative order r (elementwise)."""
    return peak_ratio ** (1.0 / QUANTITY_ORDER[quantity])


POSITION = "position"
"""The bounded position: limits.position is an interval [min, max] per joint, not a symmetric bound, and
uniform time scaling leaves positions unchanged (it cannot bring a position within its bounds)."""


def position_slack(lower, upper, scale=0.0):
    """How far a position may lie outside [lower, upper] and still meet it: LIMIT_TOLERANCE times the rounding
    scale of positions there, the largest of the finite bound magnitudes and ``scale`` (the motion's largest
    |position|, where the caller knows it). A side may be infinite (no bound: a robot's continuous joint, or
    q2 >= 0 alone). Elementwise."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    magnitude = np.maximum(np.where(np.isfinite(lower), np.abs(lower), 0.0), np.where(np.isfinite(upper), np.abs(upper), 0.0))
    return LIMIT_TOLERANCE * np.maximum(magnitude, scale)


def position_within(value, lower, upper, scale=0.0) -> np.ndarray:
    """True where lower - slack <= value <= upper + slack (position_slack; elementwise; NaN is never within)."""
    slack = position_slack(lower, upper, scale)
    return (value >= lower - slack) & (value <= upper + slack)
