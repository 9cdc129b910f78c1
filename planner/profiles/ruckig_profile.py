"""A one-joint double-S profile of exactly a given duration from Ruckig (ruckig.Ruckig with minimum_duration, one joint),
for the durations planner.profiles.double_s's shapes miss (Ruckig's include lower acceleration peaks): its 7 constant-jerk
phases, their durations polished so that the end state is exact to rounding. double_s._ruckig_profile checks the result.
Units: the joint's (positions in units, times in s)."""

from __future__ import annotations

import numpy as np

CHECK_ROUNDING = 1e-12
"""Relative allowance of the check of a profile taken from Ruckig: its duration, and |v| <= V, |a| <= A, |j| <= J by the exact
phase values."""

END_TOLERANCE = 1e-9
"""A profile taken from Ruckig must reach the goal position (of the move's position scale) and velocity (of V), and zero
acceleration (of A), to this before the end state is polished (_polish) to rounding."""


def _integrate(durations, jerks, start_position: float, start_velocity: float):
    """End (position, velocity, acceleration) of constant-jerk phases from zero acceleration (complex durations allowed)."""
    q, v, a = start_position, start_velocity, 0.0
    for tau, jerk in zip(durations, jerks):
        q, v, a = q + tau * (v + tau * (a / 2.0 + tau * jerk / 6.0)), v + tau * (a + tau * jerk / 2.0), a + tau * jerk
    return q, v, a


def _polish(durations: list[float], jerks: list[float], start_position, goal_position, v0, v1, duration, V, A) -> list[float] | None:
    """Phase durations (7,) [s] changed by the least norm (Newton, complex-step Jacobian, exact for these polynomials) so that
    they sum to `duration` and end exactly at (goal_position, v1, 0); the phases of zero length stay 0. None if that fails."""
    active = [i for i, tau in enumerate(durations) if tau > 0.0]
    scale = max(abs(start_position), abs(goal_position), abs(goal_position - start_position), 1e-300)
    weights = np.array([1.0 / duration, 1.0 / scale, 1.0 / V, 1.0 / A])
    taus = list(durations)

    def residual(values) -> np.ndarray:
        q, v, a = _integrate(values, jerks, start_position, v0)
        return np.array([sum(values) - duration, q - goal_position, v - v1, a]) * weights

    best, best_error = list(taus), float(np.max(np.abs(residual(taus))))
    for _ in range(6):
        r = residual(taus)
        error = float(np.max(np.abs(r)))
        if error < best_error:
            best, best_error = list(taus), error
        if error <= 1e-15:
            break
        jacobian = np.empty((4, len(active)))
        for column, i in enumerate(active):
            step = 1e-30 * max(taus[i], 1e-300)
            shifted = [complex(t) for t in taus]
            shifted[i] += 1j * step
            q, v, a = _integrate(shifted, jerks, start_position, v0)
            jacobian[:, column] = np.array([(sum(shifted) - duration).imag, q.imag, v.imag, a.imag]) * weights / step
        change = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
        for column, i in enumerate(active):
            taus[i] += float(change[column])
        if min(taus[i] for i in active) < 0.0:
            return None
    return best if best_error < float(np.max(np.abs(residual(taus)))) else taus


def ruckig_durations(start_position, goal_position, v0, v1, V, A, J, duration) -> tuple[list[float] | None, list[float] | None, float | None]:
    """Ruckig's profile of exactly `duration` [s] from (start_position, v0, 0) to (goal_position, v1, 0) within |v| <= V,
    |a| <= A, |j| <= J: (phase durations (7,) [s] polished (_polish), their jerks (7,) [units/s^3], Ruckig's duration [s]);
    the durations None when Ruckig finds none, its duration differs by more than CHECK_ROUNDING relative, it brakes, a
    jerk exceeds J by more than CHECK_ROUNDING, its end state misses the goal by more than END_TOLERANCE, or the polish
    fails (Ruckig's duration None when it finds no profile)."""
    import ruckig  # (loaded only when a duration needs it)

    generator, parameters, trajectory = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    parameters.current_position, parameters.current_velocity, parameters.current_acceleration = [start_position], [v0], [0.0]
    parameters.target_position, parameters.target_velocity, parameters.target_acceleration = [goal_position], [v1], [0.0]
    parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = [V], [A], [J]
    parameters.minimum_duration = duration
    try:
        result = generator.calculate(parameters, trajectory)
    except RuntimeError:
        return None, None, None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        return None, None, None
    found = float(trajectory.duration)
    profile = trajectory.profiles[0][0]
    if abs(found - duration) > CHECK_ROUNDING * duration or profile.brake.duration > 0.0:
        return None, None, found
    durations, jerks = [float(t) for t in profile.t], [float(j) for j in profile.j]
    if min(durations) < 0.0 or max(abs(j) for j in jerks) > J * (1.0 + CHECK_ROUNDING):
        return None, None, found
    scale = max(abs(start_position), abs(goal_position), abs(goal_position - start_position), 1e-300)
    q, v, a = _integrate(durations, jerks, start_position, v0)
    if abs(q - goal_position) > END_TOLERANCE * scale or abs(v - v1) > END_TOLERANCE * V or abs(a) > END_TOLERANCE * A:
        return None, None, found
    return _polish(durations, jerks, start_position, goal_position, v0, v1, duration, V, A), jerks, found
