"""Sample instants of a response: ``samples`` evenly spaced (default 101), or every ``sample_period``."""

from __future__ import annotations

import functools
import math

import numpy as np

from .caps import CAPS
from .errors import InvalidProblem

DEFAULT_SAMPLES = 101


def sample_times(problem, start: float, end: float) -> np.ndarray:
    """Sample instants over [start, end] (T,), strictly increasing, always with start first and end last:
    `samples` evenly spaced (default 101; exactly that many, both ends included), or every `sample_period`
    (start + k period; each step at most the period, up to the rounding of the times; the last one is shorter
    unless the period divides the duration, which ``duration_rounding: "up_to_period"`` makes it do).
    Raises InvalidProblem above the caps, and where the spacing is below the resolution of the times."""
    if problem.sample_period is None:
        count = problem.samples or DEFAULT_SAMPLES
        _check_resolution((end - start) / (count - 1), start, end, "samples")
        times = _steps(count) * ((end - start) / (count - 1))
        times += start
        times[-1] = end
        return times
    period = problem.sample_period
    steps = (end - start) / period * (1 + 1e-12)  # may be inf for a denormal period
    check_sample_count(problem, steps, period, end - start)
    _check_resolution(min(period, end - start), start, end, "sample_period")
    count = math.floor(steps) + 1
    times = start + period * np.arange(count)
    if count > 1 and end - times[-1] <= 1e-12 * period + 2 * _ulp(start, end):  # the last step lands on the end
        times[-1] = end
    else:  # a shorter last step (a single step when the period is longer than the duration)
        times = np.append(times, end)
    return times


def check_sample_count(problem, steps: float, period: float, duration: float) -> None:
    """Raise InvalidProblem when sampling every period [s] over duration [s] (steps: duration / period, a
    little more) would pass the caps on samples and on samples x joints."""
    if not steps < min(CAPS.max_samples, CAPS.max_sample_values // problem.dof):
        count = f"{math.floor(steps) + 2}" if math.isfinite(steps) else "unboundedly many"
        raise InvalidProblem(
            f"sample_period {period!r} over the duration {duration!r} gives {count} samples x {problem.dof} joints, "
            f"above the caps ({CAPS.max_samples} samples, {CAPS.max_sample_values} values)",
            loc=("sample_period",),
        )


def _ulp(start: float, end: float) -> float:
    """The spacing of floats at the larger magnitude of start and end [s]."""
    return math.ulp(max(abs(start), abs(end)))


def _check_resolution(spacing: float, start: float, end: float, field: str) -> None:
    """Sample instants `spacing` apart must stay distinct floats: more than 4 ulp of the times apart."""
    resolution = 4 * _ulp(start, end)
    if not spacing > resolution:
        raise InvalidProblem(
            f"{field}: samples {spacing!r} s apart are below the floating-point resolution of times near {max(abs(start), abs(end))!r} "
            f"({resolution!r} s): give fewer samples or a longer sample_period, or times nearer 0",
            loc=(field,),
        )


@functools.lru_cache(maxsize=8)
def _steps(count: int) -> np.ndarray:
    """[0, 1, ..., count - 1] as floats (read-only, shared)."""
    steps = np.arange(float(count))
    steps.flags.writeable = False
    return steps
