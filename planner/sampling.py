"""Sample instants of a response: ``samples`` evenly spaced (default 101), or every ``sample_period``.

The instants are the exact decimal values the body means, rounded once: t_k = t0 + k dt (``sample_period``) or
t0 + k (tf - t0) / (N - 1) (``samples``), computed exactly from the shortest decimals of t0, dt and tf (their
``repr``, what a body writes: 0.3, not 0.29999999999999998890) and rounded to the nearest float, so 3 x 0.3 is 0.9,
not 0.8999999999999999. That needs every exact numerator and denominator below 2^53 (``EXACT_LIMIT``: some 15
significant digits in all, the times and periods a body gives); where they are longer (a computed duration of 17
digits) the instants are t0 + k dt in floating point, within an ulp or two of the exact ones.
"""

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
    unless the period divides the duration, which ``duration_rounding: "up_to_period"`` makes it do). Each instant
    is the exact decimal value rounded once (``period_instants``, ``even_instants``; the module docstring).
    A motion of zero length (start == end: a standstill) has the one instant start. Raises InvalidProblem above the
    caps, and where the spacing is below the resolution of the times."""
    if end == start:
        return np.array([start])
    if problem.sample_period is None:
        count = problem.samples or DEFAULT_SAMPLES
        _check_resolution((end - start) / (count - 1), start, end, "samples")
        times = even_instants(start, end, count)
        times[0], times[-1] = start, end
        return times
    period = problem.sample_period
    steps = (end - start) / period * (1 + 1e-12)  # may be inf for a denormal period
    check_sample_count(problem, steps, period, end - start)
    _check_resolution(min(period, end - start), start, end, "sample_period")
    count = math.floor(steps) + 1
    times = period_instants(start, period, count)
    if count > 1 and end - times[-1] <= 1e-12 * period + 2 * _ulp(start, end):  # the last step lands on the end
        times[-1] = end
    else:  # a shorter last step (a single step when the period is longer than the duration)
        times = np.append(times, end)
    return times


EXACT_LIMIT = 2.0**53
"""Integers below this are exact floats: a quotient of two of them is the exact rational rounded once (IEEE division)."""


def decimal_parts(value: float) -> tuple[int, int]:
    """(digits, places): the shortest decimal of value (its repr) as the integer digits / 10**places, places >= 0."""
    value = float(value)  # a numpy float's repr names its type
    if value.is_integer() and abs(value) < 1e16:  # repr "123.0" (from 1e16 on it has an exponent)
        return int(value), 0
    text = repr(value)
    if "e" not in text:  # 1e-4 <= |value| < 1e16: "123.45", "0.3", "2.0"
        whole, _, fraction = text.partition(".")
        if fraction == "0":
            return int(whole), 0
        return int(whole + fraction), len(fraction)
    mantissa, _, exponent = text.partition("e")
    whole, _, fraction = mantissa.partition(".")
    places = len(fraction) - int(exponent)
    digits = int(whole + fraction)
    return (digits * 10**-places, 0) if places < 0 else (digits, places)


def _on_one_scale(a: float, b: float) -> tuple[int, int, int]:
    """(A, B, places): the shortest decimals of a and b as A / 10**places and B / 10**places."""
    digits_a, places_a = decimal_parts(a)
    digits_b, places_b = decimal_parts(b)
    if places_a < places_b:
        return digits_a * 10 ** (places_b - places_a), digits_b, places_b
    return digits_a, digits_b * 10 ** (places_a - places_b), places_a


def period_instants(start: float, period: float, count: int) -> np.ndarray:
    """(count,) the instants start + k period [s], k = 0..count-1, each the exact decimal sum rounded once (module docstring)."""
    origin, step, places = _on_one_scale(start, period)
    if places <= 22 and abs(origin) + (count - 1) * abs(step) < EXACT_LIMIT:  # 10**places is exact up to 10**22
        times = _steps(count) * float(step)  # integers, exact in floats
        times += origin
        times /= float(10**places)  # the one rounding
        return times
    times = _steps(count) * period
    times += start
    return times


def period_instant(start: float, period: float, k: int) -> float:
    """The instant start + k period [s] of period_instants (the same rule and the same float)."""
    origin, step, places = _on_one_scale(start, period)
    if places <= 22 and abs(origin) + k * abs(step) < EXACT_LIMIT:
        return (float(k) * float(step) + origin) / float(10**places)
    return float(k) * period + start


def even_instants(start: float, end: float, count: int) -> np.ndarray:
    """(count,) the instants start + k (end - start) / (count - 1) [s], each the exact rational rounded once (module docstring)."""
    origin, last, places = _on_one_scale(start, end)
    gaps = count - 1
    if places <= 15 and gaps * 10**places < EXACT_LIMIT and gaps * (abs(origin) + abs(last - origin)) < EXACT_LIMIT:
        times = _steps(count) * float(last - origin)  # integers, exact in floats
        times += origin * gaps
        times /= float(gaps * 10**places)  # the one rounding (the denominator is exact)
        return times
    times = _steps(count) * ((end - start) / gaps)
    times += start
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
