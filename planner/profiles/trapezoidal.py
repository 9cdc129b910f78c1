"""One joint's trapezoidal (LSPB) velocity profile in closed form: accelerate, coast, decelerate.

Three phases, some possibly of zero length: constant acceleration a1 from the start velocity v0 to the
peak velocity vp, a coast at vp, constant acceleration a3 from vp to the goal velocity v1 (|a1|, |a3| = A,
the acceleration used). With dq = goal - start, rest to rest, the minimum time is

    T = dq/V + V/A          with a coast (V^2/A < |dq|),
    T = 2 sqrt(|dq|/A)      without (triangular, V^2/A >= |dq|; seed 002 Q6: A = V^2/dq has no coast).

With boundary velocities (|v0|, |v1| <= V) the phase-1 and phase-3 distances are (vp^2 - v0^2)/(2 a1) and
(v1^2 - vp^2)/(2 a3), and the profile may reverse (overshoot and come back) when the boundary velocities
do not leave room to stop in |dq|. Units: the caller's, positions in units, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleProblem

RELATIVE = 1e-12
"""Rounding allowance of the sign and length checks, relative to the profile's own scale."""


@dataclass(frozen=True)
class TrapezoidalPhases:
    """A trapezoidal profile of one joint, from t = 0.

    start_position [units], start_velocity [units/s]; durations (3,) [s] of acceleration, coast and
    deceleration; accelerations (3,) [units/s^2] (the coast's is 0)."""

    start_position: float
    start_velocity: float
    durations: np.ndarray
    accelerations: np.ndarray

    def breaks(self) -> np.ndarray:
        """(4,) phase boundaries from 0 [s]."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def duration(self) -> float:
        return float(self.durations.sum())

    @property
    def peak_velocity(self) -> float:
        """The coast velocity vp [units/s]."""
        return self.start_velocity + self.accelerations[0] * self.durations[0]

    def coefficients(self) -> np.ndarray:
        """(3, 3) local power basis per phase: q(t) = c0 + c1 (t - t_i) + c2 (t - t_i)^2 in phase i."""
        out = np.zeros((3, 3))
        q, v = self.start_position, self.start_velocity
        for i, (h, a) in enumerate(zip(self.durations.tolist(), self.accelerations.tolist())):
            out[i] = (q, v, 0.5 * a)
            q, v = q + v * h + 0.5 * a * h * h, v + a * h
        return out

    def rows(self) -> tuple[list[float], list[list[float]]]:
        """Plain-float (breaks (4,) from 0 [s], coefficients (3, 3) as in ``coefficients``): the synchronization's fast path."""
        breaks, rows = [0.0], []
        q, v = float(self.start_position), float(self.start_velocity)
        for h, a in zip(self.durations.tolist(), self.accelerations.tolist()):
            rows.append([q, v, 0.5 * a])
            q, v = q + v * h + 0.5 * a * h * h, v + a * h
            breaks.append(breaks[-1] + h)
        return breaks, rows

    def states_at(self, t) -> np.ndarray:
        """(3, T) position, velocity, acceleration at times t (T,) from 0 [s]; after the end the goal state continues
        at constant velocity."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        breaks, c = self.breaks(), self.coefficients()
        i = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, 2)
        x = t - breaks[i]
        k = c[i]
        return np.array([k[:, 0] + x * (k[:, 1] + x * k[:, 2]), k[:, 1] + 2 * x * k[:, 2], 2 * k[:, 2]])


def _upper(distance: float, v0: float, v1: float, velocity_limit: float, acceleration: float):
    """The profile that rises to vp >= max(v0, v1) (positive direction), or None when it cannot reach v1 within
    distance: (t1, tc, t3, a1, a3)."""
    floor = max(v0, v1)
    scale = max(abs(distance), (v0 * v0 + v1 * v1) / acceleration, 1e-300)
    if (2 * floor * floor - v0 * v0 - v1 * v1) / (2 * acceleration) > distance + RELATIVE * scale:
        return None
    peak = math.sqrt(max(acceleration * distance + 0.5 * (v0 * v0 + v1 * v1), 0.0))
    peak = max(min(peak, velocity_limit), floor)
    t1, t3 = (peak - v0) / acceleration, (peak - v1) / acceleration
    rest = distance - (peak * peak - v0 * v0) / (2 * acceleration) - (peak * peak - v1 * v1) / (2 * acceleration)
    coast = max(rest, 0.0) / peak if peak > 0 else 0.0
    return t1, coast, t3, acceleration, -acceleration


def minimum_time_profile(start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit) -> TrapezoidalPhases:
    """The minimum-time profile within |v| <= velocity_limit (may be inf) and |a| <= acceleration_limit (> 0).

    Raises InfeasibleProblem when a boundary velocity exceeds the velocity limit."""
    q0, q1, v0, v1 = map(float, (start_position, goal_position, start_velocity, goal_velocity))
    V, A = float(velocity_limit), float(acceleration_limit)
    _check_boundary(v0, v1, V)
    dq = q1 - q0
    best = None
    for sign in (1.0, -1.0) if dq >= 0 else (-1.0, 1.0):
        found = _upper(sign * dq, sign * v0, sign * v1, V, A)
        if found is not None:
            t1, tc, t3, a1, a3 = found
            if best is None or t1 + tc + t3 < sum(best[0][:3]):
                best = ((t1, tc, t3), (sign * a1, 0.0, sign * a3))
    if best is None:  # unreachable: one of the two directions always fits (module docstring)
        raise InfeasibleProblem(f"no trapezoidal profile from {v0!r} to {v1!r} over {dq!r} with acceleration {A!r}")
    return TrapezoidalPhases(q0, v0, np.array(best[0]), np.array(best[1]))


def _check_boundary(v0: float, v1: float, velocity_limit: float) -> None:
    for name, v in (("start velocity", v0), ("end velocity", v1)):
        if abs(v) > velocity_limit * (1 + 1e-12):
            raise InfeasibleProblem(f"the {name} {v!r} exceeds the velocity limit {velocity_limit!r}", loc=("limits", "velocity"))


def _with_acceleration(dq: float, v0: float, v1: float, V: float, A: float, T: float):
    """A profile of exactly T s with |a| = A in its ramps and a coast at vp, |vp| <= V, or None: (durations, accelerations).

    Each sign pattern of the ramps (s1 = sign(vp - v0), s3 = sign(v1 - vp)) makes T vp = (distance in ramps
    and coast) a quadratic in vp: (s1 - s3)/(2A) vp^2 + ((s3 v1 - s1 v0)/A - T) vp + dq + (s1 v0^2 - s3 v1^2)/(2A) = 0."""
    scale = max(abs(v0), abs(v1), abs(dq) / T, A * T)
    candidates = []
    for s1 in (1.0, -1.0):
        for s3 in (1.0, -1.0):
            a2, a1c, a0 = (s1 - s3) / (2 * A), (s3 * v1 - s1 * v0) / A - T, dq + (s1 * v0 * v0 - s3 * v1 * v1) / (2 * A)
            if a2 == 0.0:
                roots = [-a0 / a1c] if a1c != 0 else []
            else:
                disc = a1c * a1c - 4 * a2 * a0
                if disc < -(RELATIVE * a1c * a1c):
                    continue
                root = math.sqrt(max(disc, 0.0))
                q = -0.5 * (a1c + math.copysign(root, a1c))  # the stable pair of roots
                roots = [q / a2, a0 / q] if q != 0 else [0.0]
            for vp in roots:
                t1, t3 = s1 * (vp - v0) / A, s3 * (v1 - vp) / A
                coast = T - t1 - t3
                if min(t1, t3, coast) < -RELATIVE * T or abs(vp) > V * (1 + 1e-12):
                    continue
                t1, t3 = max(t1, 0.0), max(t3, 0.0)
                coast = max(T - t1 - t3, 0.0)
                reached = v0 * t1 + 0.5 * s1 * A * t1 * t1 + vp * coast + vp * t3 + 0.5 * s3 * A * t3 * t3
                if abs(reached - dq) <= 1e-9 * max(abs(dq), scale * T):
                    candidates.append((abs(vp) if coast > 0 else math.inf, (t1, coast, t3), (s1 * A, 0.0, s3 * A)))
    if not candidates:
        return None
    candidates.sort(key=lambda c: c[0])
    return candidates[0][1], candidates[0][2]


def profile_with_duration(
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, duration
) -> TrapezoidalPhases:
    """A profile of exactly ``duration`` s within the limits (velocity_limit may be inf; acceleration_limit None:
    the least acceleration that meets the duration). Raises InfeasibleProblem naming the limit the duration would need."""
    q0, q1, v0, v1 = map(float, (start_position, goal_position, start_velocity, goal_velocity))
    V, T, dq = float(velocity_limit), float(duration), q1 - q0
    _check_boundary(v0, v1, V)
    if dq == 0.0 and v0 == 0.0 and v1 == 0.0:
        return TrapezoidalPhases(q0, 0.0, np.array([0.0, T, 0.0]), np.zeros(3))
    if acceleration_limit is None:
        A = _least_acceleration(dq, v0, v1, V, T)
    else:
        A = float(acceleration_limit)
    found = _with_acceleration(dq, v0, v1, V, A, T)
    if found is None:
        shortest = minimum_time_profile(q0, q1, v0, v1, V, A).duration()
        if T >= shortest:
            raise InfeasibleProblem(
                f"duration {T!r} s is in a blocked interval: with start velocity {v0!r} and end velocity {v1!r} over {dq!r} no "
                f"profile within the limits takes exactly that long (it arrives too early, or would have to reverse, which takes "
                f"longer); the minimum is {shortest!r} s: give a duration nearer it, or a longer one",
                loc=("duration",),
            )
        raise InfeasibleProblem(_needs(dq, v0, v1, V, A, T, acceleration_limit is not None), loc=("duration",))
    durations = np.array(found[0])
    durations[1] = T - durations[0] - durations[2]  # the phases sum to T to the last bit that allows
    return TrapezoidalPhases(q0, v0, durations, np.array(found[1]))


def _bisect_log(feasible, low: float, high: float, steps: int = 200) -> float | None:
    """The least x in [low, high] with feasible(x) (monotone: False below, True above), to ~1e-15 relative; None if high fails."""
    if not feasible(high):
        return None
    if feasible(low):
        return low
    for _ in range(steps):
        middle = math.sqrt(low * high)
        if feasible(middle):
            high = middle
        else:
            low = middle
        if high <= low * (1 + 1e-15):
            break
    return high


def _least_acceleration(dq, v0, v1, V, T) -> float:
    scale = max(abs(dq) / (T * T), abs(v0) / T, abs(v1) / T, 1e-300)
    A = _bisect_log(lambda a: _with_acceleration(dq, v0, v1, V, a, T) is not None, scale * 1e-12, scale * 1e12)
    if A is None:
        raise InfeasibleProblem(_needs(dq, v0, v1, V, scale * 1e12, T, False), loc=("duration",))
    return A


def _needs(dq, v0, v1, V, A, T, acceleration_given: bool) -> str:
    """Why no profile takes exactly T s, with the limit value it would need: the velocity when even an unbounded
    acceleration would not do within limits.velocity, else the acceleration."""
    scale = max(abs(dq) / (T * T), abs(v0) / T, abs(v1) / T, A, 1e-300)
    huge = scale * 1e12
    if math.isfinite(V) and minimum_time_profile(0.0, dq, v0, v1, V, huge).duration() >= T * (1 - 1e-9):
        speed = _bisect_log(lambda w: _with_acceleration(dq, v0, v1, w, huge, T) is not None, V, max(V, abs(dq) / T) * 1e6)
        if speed is not None:
            return (
                f"duration {T!r} s is too short for limits.velocity {V!r}: it would need limits.velocity above {speed:.9g} "
                "(and more acceleration), or a longer duration"
            )
    more_acceleration = _bisect_log(lambda a: _with_acceleration(dq, v0, v1, V, a, T) is not None, A, huge)
    if more_acceleration is not None and acceleration_given:
        return (
            f"duration {T!r} s is too short for limits.acceleration {A!r}: it would need limits.acceleration >= {more_acceleration:.9g} "
            "(or a longer duration)"
        )
    return f"no trapezoidal profile takes exactly {T!r} s from velocity {v0!r} to {v1!r} over {dq!r}: give another duration"


def blended_through_vias(positions, velocity_limit, acceleration_limit, start_time: float = 0.0):
    """Linear segments with parabolic blends through positions (N+1, dof), at rest at both ends (the mstraj kind).

    Leg k (from positions[k-1] to positions[k]) is a straight joint-space line at velocity v_k = dq_k / T_k,
    its duration T_k set by the slowest joint at its velocity limit; the line reaches positions[k] at the
    instant tau_k. At each position a parabolic blend of duration tb_k = max_j |v_k+1 - v_k| / A_j, centred on
    tau_k, turns one line into the next (v_0 = v_N+1 = 0: the start and goal blends begin and end at rest,
    exactly at the start and goal positions). The vias themselves are passed at a distance |v_k+1 - v_k| tb_k / 8
    (the blend cuts the corner). Legs are lengthened until neighbouring blends do not overlap:
    T_k >= (tb_k-1 + tb_k) / 2. Consecutive equal positions are one. velocity_limit, acceleration_limit: (dof,).

    Returns (breaks (p+1,) absolute [s], coefficients (p, dof, 3) local power basis per piece, tau (N+1,) [s]:
    the start, the instants nearest each via, the end)."""
    q = np.asarray(positions, dtype=float)
    keep = np.concatenate([[True], (np.diff(q, axis=0) != 0).any(axis=1)])
    q = q[keep]
    V, A = np.asarray(velocity_limit, dtype=float), np.asarray(acceleration_limit, dtype=float)
    dq = np.diff(q, axis=0)  # (N, dof)
    if dq.shape[0] == 0:
        raise InfeasibleProblem("every position is the same: there is nothing to blend", loc=("positions",))
    legs = np.max(np.abs(dq) / V, axis=1)  # (N,)

    def blends(legs):
        v = np.vstack([np.zeros(q.shape[1]), dq / legs[:, None], np.zeros(q.shape[1])])  # (N+2, dof): v_0 .. v_N+1
        return v, np.max(np.abs(np.diff(v, axis=0)) / A, axis=1)  # (N+1,)

    for _ in range(1000):
        v, tb = blends(legs)
        needed = 0.5 * (tb[:-1] + tb[1:])
        if (legs >= needed * (1 - 1e-12)).all():
            break
        legs = np.maximum(legs, needed)
    else:
        raise InfeasibleProblem("the blends through the vias do not settle: the legs keep overlapping", loc=("positions",))
    tau = start_time + 0.5 * tb[0] + np.concatenate([[0.0], np.cumsum(legs)])  # line k passes positions[k] at tau[k]
    breaks, rows = [start_time], []
    for k in range(q.shape[0]):  # blend k around tau[k], then line k+1 to the next blend
        half_acceleration = 0.5 * (v[k + 1] - v[k]) / tb[k] if tb[k] > 0 else np.zeros(q.shape[1])  # no turn: a blend of length 0
        rows.append(np.stack([q[k] - 0.5 * tb[k] * v[k], v[k], half_acceleration], axis=1))
        breaks.append(tau[k] + 0.5 * tb[k])
        if k + 1 < q.shape[0]:
            rows.append(np.stack([q[k] + 0.5 * tb[k] * v[k + 1], v[k + 1], np.zeros(q.shape[1])], axis=1))
            breaks.append(tau[k + 1] - 0.5 * tb[k + 1])
    ends = np.array([start_time, *tau[1:-1], tau[-1] + 0.5 * tb[-1]])
    return np.array(breaks), np.stack(rows), ends
