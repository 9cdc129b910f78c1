"""Straight-line scalar closed forms for the commonest profile request: one move, every joint from rest to rest,
time-synchronized, minimum time (no ``duration``). Plain Python floats and ``math`` (for a handful of joints the
per-call overhead of numpy or of the general one-joint functions costs more than the arithmetic); the same formulas
as planner.profiles.double_s and planner.profiles.trapezoidal in that case (module docstrings there), the same
phase-rounding rules. Any other request, or an input the general functions would reject (a zero displacement, a
non-finite or non-positive limit), returns None: the general path answers it, with its messages.
"""

from __future__ import annotations

import math

from .double_s import ROUNDING, ZERO_PHASE, _rest_to_rest_cruise_velocity

PEAK_PHASES = {"double_s": (3, 1, 0), "trapezoidal": (1, 0, 0)}
"""The phase at whose start each rest-to-rest profile first reaches its peak velocity, acceleration and jerk: double-S the
cruise (or the single peak), the end of the first jerk phase, the first phase; trapezoidal the coast (or the peak), the
first ramp, and its start for the jerk (0 everywhere). Later equal values (the cruise's end, the braking) are ties."""


def _positive(*values: float) -> bool:
    return all(math.isfinite(x) and x > 0.0 for x in values)


def _change(delta: float, A: float, J: float) -> tuple[float, float]:
    """(jerk phase, constant-acceleration phase) [s] of the minimal-time velocity change delta > 0 (double_s._change)."""
    if delta * J >= A * A:
        return A / J, max(delta / A - A / J, 0.0)
    return math.sqrt(delta / J), 0.0


def _double_s_phases(height: float, peak: float, cruise: float, A: float, J: float) -> list[float]:
    """The 7 durations [s] of the rest-to-rest change 0 -> peak, cruise, peak -> 0 (double_s._build's rounding rules)."""
    jerk_time, constant_time = _change(peak, A, J) if peak > ZERO_PHASE * peak else (0.0, 0.0)
    if not constant_time > ZERO_PHASE * A / J:
        constant_time = 0.0
    if not cruise * peak > ZERO_PHASE * height:
        cruise = 0.0
    return [jerk_time, constant_time, jerk_time, cruise, jerk_time, constant_time, jerk_time]


def _integrate(start_position: float, durations: list[float], jerks: list[float]) -> list[list[float]]:
    """Coefficient rows [q, v, a/2, j/6] of each constant-jerk phase from rest at start_position (double_s.Phases.rows)."""
    rows = []
    q, v, a = start_position, 0.0, 0.0
    for tau, jerk in zip(durations, jerks):
        rows.append([q, v, a / 2.0, jerk / 6.0])
        q, v, a = q + tau * (v + tau * (a / 2.0 + tau * jerk / 6.0)), v + tau * (a + tau * jerk / 2.0), a + tau * jerk
    return rows


def _total(durations: list[float]) -> float:
    total = 0.0
    for tau in durations:
        total += tau
    return total


def double_s_rest_to_rest(start: list[float], goal: list[float], V: list[float], A: list[float], J: list[float]):
    """Time-synchronized minimum-time double-S, every joint at rest at both ends: (durations (dof, 7) [s], rows
    (dof, 7, 4), each joint's minimum [s], the common duration [s], PEAK_PHASES) as lists, or None (the general path)."""
    joints = []
    for q0, q1, v, a, j in zip(start, goal, V, A, J):
        if not (_positive(v, a, j) and math.isfinite(q0) and math.isfinite(q1)) or q1 == q0:
            return None
        sign = math.copysign(1.0, q1 - q0)
        height = sign * (q1 - q0)
        jerk_time, constant_time = _change(v, a, j)
        at_limit = 0.5 * v * (2.0 * jerk_time + constant_time)
        at_limit += at_limit  # D(V) = V T(V): the two changes cover the same
        if at_limit <= height:
            peak, cruise = v, (height - at_limit) / v
        else:
            full = a * a / j
            peak = (height * math.sqrt(j) / 2.0) ** (2.0 / 3.0)
            if peak >= full:
                peak = 2.0 * a * height / (full + math.sqrt(full * full + 4.0 * a * height))
            peak, cruise = min(peak, v), 0.0
        durations = _double_s_phases(height, peak, cruise, a, j)
        joints.append((q0, sign, height, v, a, j, durations, _total(durations)))
    minimum = [joint[7] for joint in joints]
    target = max(minimum)
    all_durations, all_rows = [], []
    for q0, sign, height, _v, a, j, durations, shortest in joints:
        if target > shortest * (1.0 + ROUNDING):
            full = a * a / j
            jerk_time, constant_time = _change(full, a, j)
            change = 2.0 * jerk_time + constant_time  # T(A^2/J)
            reach = 0.5 * full * change
            reach += reach  # D(A^2/J)
            if reach <= height and target <= change + change + (height - reach) / full:
                b = a * target - full  # both changes reach A: the smaller root of vc^2 - (A T - A^2/J) vc + A h = 0
                cruise_velocity = 2.0 * a * height / (b + math.sqrt(max(b * b - 4.0 * a * height, 0.0)))
            else:
                cruise_velocity = _rest_to_rest_cruise_velocity(height, a, j, target)
            jerk_time, constant_time = _change(cruise_velocity, a, j)
            covered = 0.5 * cruise_velocity * (2.0 * jerk_time + constant_time)
            covered += covered
            durations = _double_s_phases(height, cruise_velocity, (height - covered) / cruise_velocity, a, j)
        jerk = sign * j
        all_durations.append(durations)
        all_rows.append(_integrate(q0, durations, [jerk, 0.0, -jerk, 0.0, -jerk, 0.0, jerk]))
    return all_durations, all_rows, minimum, target, PEAK_PHASES["double_s"]


def trapezoidal_rest_to_rest(start: list[float], goal: list[float], V: list[float], A: list[float]):
    """Time-synchronized minimum-time trapezoidal profiles, every joint at rest at both ends: (durations (dof, 3) [s],
    rows (dof, 3, 3), each joint's minimum [s], the common duration [s], PEAK_PHASES) as lists, or None (the general path).

    Minimum: vp = min(sqrt(A |dq|), V), ramps vp/A, a coast (|dq| - vp^2/A)/vp. Exactly T (> the minimum): the smaller
    root of vp^2/A - T vp + |dq| = 0 in its stable form vp = |dq| / ((T + sqrt(T^2 - 4 |dq|/A)) / 2), the coast the rest."""
    joints = []
    for q0, q1, v, a in zip(start, goal, V, A):
        if not (_positive(v, a) and math.isfinite(q0) and math.isfinite(q1)) or q1 == q0:
            return None
        sign = math.copysign(1.0, q1 - q0)
        height = sign * (q1 - q0)
        peak = min(math.sqrt(a * height), v)
        ramp = peak / a
        coast = max(height - peak * peak / (2 * a) - peak * peak / (2 * a), 0.0) / peak
        durations = [ramp, coast, ramp]
        joints.append((q0, sign, height, v, a, durations, ramp + coast + ramp))
    minimum = [joint[6] for joint in joints]
    target = max(minimum)
    all_durations, all_rows = [], []
    for q0, sign, height, v, a, durations, shortest in joints:
        if target > shortest * (1.0 + ROUNDING):
            peak = height / (0.5 * (target + math.sqrt(max(target * target - 4.0 * height / a, 0.0))))
            if peak > v * (1 + 1e-12):
                return None
            ramp = peak / a
            durations = [ramp, target - ramp - ramp, ramp]
        acceleration = sign * a
        rows, q, velocity = [], q0, 0.0
        for tau, acc in zip(durations, (acceleration, 0.0, -acceleration)):
            rows.append([q, velocity, 0.5 * acc])
            q, velocity = q + velocity * tau + 0.5 * acc * tau * tau, velocity + acc * tau
        all_durations.append(durations)
        all_rows.append(rows)
    return all_durations, all_rows, minimum, target, PEAK_PHASES["trapezoidal"]
