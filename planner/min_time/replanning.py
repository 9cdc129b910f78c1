"""A family re-planned on other segment durations: what every duration search of planner.min_time verifies."""

from __future__ import annotations

import numpy as np

from ..plan import solve


def replan(problem, start_time: float, durations: np.ndarray):
    """The problem's family re-planned with segment durations (m,) [s] from start_time: a PiecewisePolynomial."""
    breaks = start_time + np.concatenate([[0.0], np.cumsum(durations)])
    return solve(problem.with_times(breaks), time_scaling="none").trajectory
