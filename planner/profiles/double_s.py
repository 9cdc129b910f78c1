"""One joint's double-S (jerk-limited, 7-phase S-curve) profile in closed form.

Seven phases of constant jerk, some possibly of zero length: a velocity change from the start velocity v0
to the peak velocity vp (jerk +J, constant acceleration, jerk -J), a cruise at vp, a velocity change from vp
to the goal velocity v1 (jerk -J, constant deceleration, jerk +J). The acceleration is 0 at both ends and
during the cruise. Position degrees per phase: 3-2-3-1-3-2-3.

Derivation (the constraints of Biagiotti & Melchiorri, ch. 3). A velocity change of size dv >= 0 with
|a| <= A, |j| <= J that starts and ends at zero acceleration takes, at the least,

    T(dv) = dv/A + A/J          when dv >= A^2/J (the acceleration A is reached: constant-acceleration phase),
    T(dv) = 2 sqrt(dv/J)        otherwise (triangular acceleration, peak sqrt(dv J) < A),

and, its acceleration being symmetric in time, it covers (va + vb)/2 T(|vb - va|). With h = s (goal - start)
the displacement in the motion's direction s = sign(goal - start) (for goal == start the side where the
change does not pass the goal, s = -sign(v0 + v1)) and u0 = s v0, u1 = s v1, the distance of
the two velocity changes through vp >= lo = max(u0, u1, 0),

    D(vp) = (u0 + vp)/2 T(vp - u0) + (vp + u1)/2 T(vp - u1),

is strictly increasing in vp. The minimal duration cruises at the highest vp it can: vp = V and a cruise of
(h - D(V))/V when D(V) <= h, otherwise no cruise and vp the root of D(vp) = h. Rest to rest the root is closed
form: vp = (h sqrt(J)/2)^(2/3) when vp < A^2/J, vp = 2 A h / (A^2/J + sqrt((A^2/J)^2 + 4 A h)) otherwise. With
boundary velocities it is closed form (a quadratic) when both changes reach A, and a bracketed root
(scipy.optimize.brentq to machine precision) on the monotone D otherwise. A boundary velocity pointing away
from the goal is covered (the profile reverses once). When D(lo) > h the fastest change from v0 to v1 alone
would carry the joint past the goal: the motion overshoots and returns, its velocity falling below min(u0, u1)
(past zero when need be) to the largest vp with D(vp) = h, then back (_overshoot_peak); the changes' time grows
as vp falls, so that is the minimum.

Exactly a given duration (time synchronization): a change to a cruise velocity vc, a cruise, a change to v1, vc
in [-V, V] forward or backward (profile_with_duration). A duration no such profile takes (about 1-2% of random
exact durations with boundary velocities) is asked of Ruckig (minimum_duration, one joint: its shapes include lower
acceleration peaks), whose profile is checked, not trusted (_ruckig_profile: duration, goal state, limits by the exact
phase values), and its end state polished to rounding; when Ruckig does not take it either, planner.errors.ShapeNotSupported
names the nearest durations built, never InfeasibleProblem; only a duration below the minimum is infeasible.
Units: the joint's (positions in units, times in s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import InfeasibleProblem, InvalidProblem, ShapeNotSupported
from .constants import ROUNDING, ZERO_PHASE
from .kernels import rest_to_rest_cruise_velocity, rest_to_rest_peak_velocity
from .ruckig_profile import CHECK_ROUNDING, END_TOLERANCE, ruckig_durations


def brentq(*args, **kwargs):
    """scipy.optimize.brentq, imported on the first call (scipy.optimize is ~0.1 s of `import planner` that most
    processes never need); the import rebinds this module's name to scipy's own, so later calls cost what scipy's do."""
    from scipy.optimize import brentq as scipy_brentq

    globals()["brentq"] = scipy_brentq
    return scipy_brentq(*args, **kwargs)


_PHASE_JERK_SIGNS = np.array([1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0])


@dataclass(frozen=True, eq=False)
class Phases:
    """A double-S profile of one joint, from t = 0.

    durations (7,) [s] of: jerk +, constant acceleration, jerk -, cruise, jerk -, constant deceleration, jerk +
    (some possibly 0; for a profile of `profile_with_duration` the signs of `jerks` say each change's direction; a profile
    taken from Ruckig, _ruckig_profile, keeps its 7 constant-jerk phases instead, each with a jerk in [-J, J]);
    jerks (7,) [units/s^3] the constant jerk of each phase; start_position [units], start_velocity [units/s],
    start_acceleration [units/s^2]."""

    durations: np.ndarray
    jerks: np.ndarray
    start_position: float
    start_velocity: float
    start_acceleration: float = 0.0

    def breaks(self) -> np.ndarray:
        """(8,) phase boundaries from 0 [s]."""
        return np.array(self._break_list)

    @cached_property
    def _break_list(self) -> list[float]:
        breaks = [0.0]
        for tau in np.asarray(self.durations, dtype=float).tolist():
            breaks.append(breaks[-1] + tau)
        return breaks

    def duration(self) -> float:
        """Total duration [s]."""
        return self._duration

    @cached_property
    def _duration(self) -> float:
        return float(np.sum(self.durations))

    @cached_property
    def _state_list(self) -> list[tuple[float, float, float]]:
        """(8,) (position, velocity, acceleration) at each break, plain floats."""
        states = [(float(self.start_position), float(self.start_velocity), float(self.start_acceleration))]
        q, v, a = states[0]
        for tau, jerk in zip(np.asarray(self.durations, dtype=float).tolist(), np.asarray(self.jerks, dtype=float).tolist(), strict=True):
            q, v, a = q + tau * (v + tau * (a / 2.0 + tau * jerk / 6.0)), v + tau * (a + tau * jerk / 2.0), a + tau * jerk
            states.append((q, v, a))
        return states

    @cached_property
    def _states(self) -> np.ndarray:
        return np.array(self._state_list)

    def rows(self) -> tuple[list[float], list[list[float]]]:
        """Plain-float (breaks (8,) from 0 [s], coefficients (7, 4) as in ``coefficients``): the synchronization's fast path."""
        jerks = np.asarray(self.jerks, dtype=float).tolist()
        return self._break_list, [[q, v, a / 2.0, j / 6.0] for (q, v, a), j in zip(self._state_list, jerks)]

    def break_states(self) -> np.ndarray:
        """(8, 3) position, velocity, acceleration at each break, integrated exactly phase by phase."""
        return self._states.copy()

    def coefficients(self) -> np.ndarray:
        """(7, 4) local power-basis coefficients: q(t_i + tau) = c0 + c1 tau + c2 tau^2 + c3 tau^3 on phase i."""
        coefficients = np.empty((7, 4))
        coefficients[:, :2] = self._states[:7, :2]
        coefficients[:, 2] = self._states[:7, 2] / 2.0
        coefficients[:, 3] = np.asarray(self.jerks, dtype=float) / 6.0
        return coefficients

    def states_at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact position, velocity, acceleration at times t [s] (any shape; clipped to [0, duration])."""
        times = np.clip(np.asarray(t, dtype=float), 0.0, self.duration())
        breaks = self.breaks()
        phase = np.clip(np.searchsorted(breaks, times, side="right") - 1, 0, 6)
        tau = times - breaks[phase]
        c = self.coefficients()[phase]
        c0, c1, c2, c3 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
        position = c0 + tau * (c1 + tau * (c2 + tau * c3))
        velocity = c1 + tau * (2.0 * c2 + tau * 3.0 * c3)
        acceleration = 2.0 * c2 + 6.0 * c3 * tau
        return position, velocity, acceleration

    @property
    def peak_velocity(self) -> float:
        """The signed velocity of largest magnitude reached [units/s]: at a break, or inside a phase whose acceleration
        crosses 0 (a + jerk tau = 0: v - a^2 / (2 jerk); only in the shapes taken from Ruckig, _ruckig_profile)."""
        velocities = [state[1] for state in self._state_list]
        for (_, v, a), tau, jerk in zip(
            self._state_list, np.asarray(self.durations, dtype=float).tolist(), np.asarray(self.jerks, dtype=float).tolist()
        ):
            if jerk != 0.0 and 0.0 < -a / jerk < tau:
                velocities.append(v - a * a / (2.0 * jerk))
        return float(max(velocities, key=abs))

    @property
    def peak_acceleration(self) -> float:
        """The signed acceleration of largest magnitude reached [units/s^2] (piecewise linear: at breaks)."""
        accelerations = self._states[:, 2]
        return float(accelerations[np.argmax(np.abs(accelerations))])


def _change(delta_velocity: float, acceleration_limit: float, jerk_limit: float) -> tuple[float, float]:
    """Minimal-time velocity change of size delta_velocity >= 0 from and to zero acceleration: (jerk phase, constant phase) [s]."""
    if delta_velocity <= 0.0:
        return 0.0, 0.0
    if delta_velocity * jerk_limit >= acceleration_limit * acceleration_limit:
        return acceleration_limit / jerk_limit, max(delta_velocity / acceleration_limit - acceleration_limit / jerk_limit, 0.0)
    return math.sqrt(delta_velocity / jerk_limit), 0.0


def _change_time(delta_velocity: float, acceleration_limit: float, jerk_limit: float) -> float:
    jerk_time, constant_time = _change(delta_velocity, acceleration_limit, jerk_limit)
    return 2.0 * jerk_time + constant_time


def _change_distance(from_velocity: float, to_velocity: float, acceleration_limit: float, jerk_limit: float) -> float:
    """Distance [units] of the minimal-time change from_velocity -> to_velocity (symmetric acceleration: mean velocity times time)."""
    return 0.5 * (from_velocity + to_velocity) * _change_time(abs(to_velocity - from_velocity), acceleration_limit, jerk_limit)


def _through_distance(peak: float, u0: float, u1: float, acceleration_limit: float, jerk_limit: float) -> float:
    """D(peak): distance of the changes u0 -> peak -> u1 without cruise [units]."""
    return _change_distance(u0, peak, acceleration_limit, jerk_limit) + _change_distance(peak, u1, acceleration_limit, jerk_limit)


def _check_limits(velocity_limit: float, acceleration_limit: float, jerk_limit: float) -> None:
    for name, value in (("velocity_limit", velocity_limit), ("acceleration_limit", acceleration_limit), ("jerk_limit", jerk_limit)):
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidProblem(f"{name} must be a finite number > 0 (got {value!r}); give a positive limit", loc=(name,))


def _check_boundary_velocity(name: str, value: float, velocity_limit: float) -> float:
    if not math.isfinite(value):
        raise InvalidProblem(f"{name} must be a finite number (got {value!r})", loc=(name,))
    if abs(value) > velocity_limit * (1.0 + ROUNDING):
        raise InfeasibleProblem(
            f"{name} {value:.6g} exceeds velocity_limit {velocity_limit:.6g}: give |{name}| <= velocity_limit or raise velocity_limit",
            loc=(name,),
        )
    return max(-velocity_limit, min(velocity_limit, value))


def _peak_velocity(height: float, u0: float, u1: float, velocity_limit: float, acceleration_limit: float, jerk_limit: float) -> float:
    """The root vp in [max(u0, u1, 0), velocity_limit] of D(vp) = height (the caller checked it is bracketed)."""
    A, J = acceleration_limit, jerk_limit
    full = A * A / J  # velocity change that just reaches A
    if u0 == 0.0 and u1 == 0.0:
        return rest_to_rest_peak_velocity(height, velocity_limit, A, J)
    low = max(u0, u1, 0.0)
    knots = sorted({low, velocity_limit, *(u + full for u in (u0, u1) if low < u + full < velocity_limit)})
    # the first knot interval whose right end covers height (D is increasing on [low, velocity_limit])
    right_index = next((i for i in range(1, len(knots)) if _through_distance(knots[i], u0, u1, A, J) >= height), len(knots) - 1)
    left, right = knots[right_index - 1], knots[right_index]
    if left >= max(u0, u1) + full:
        # both changes reach A: vp^2 + (A^2/J) vp + A c = 0
        c = (u0 + u1) * A / (2.0 * J) - (u0 * u0 + u1 * u1) / (2.0 * A) - height
        peak = -2.0 * A * c / (full + math.sqrt(max(full * full - 4.0 * A * c, 0.0)))
        return min(max(peak, left), right)
    scale = max(abs(left), abs(right))
    return brentq(lambda vp: _through_distance(vp, u0, u1, A, J) - height, left, right, xtol=1e-300 + 1e-17 * scale, rtol=8.9e-16, maxiter=400)


OVERSHOOT_GRID = 64
"""Points of the scan for the largest root of D(vp) = h below min(u0, u1) (D is not monotone there)."""


def _overshoot_peak(height: float, u0: float, u1: float, V: float, A: float, J: float) -> tuple[float, float]:
    """Overshoot and return, when the direct change covers more than height: (peak, cruise [s]).

    The velocity passes below m = min(u0, u1) to vp, then comes back: the changes take T(u0 - vp) + T(u1 - vp),
    increasing as vp falls, so the minimal duration is at the largest vp in [-V, m) with D(vp) = height
    (D(m) = the direct change's distance > height). D is not monotone just below m (time spent at positive
    velocity), so the largest root is bracketed on a scan from m down to -V (denser near m), then
    scipy.optimize.brentq to machine precision. When D(-V) > height still, the joint cruises at -V for
    (D(-V) - height)/V. Oriented velocities (module docstring)."""
    top = min(u0, u1)
    span = top + V

    def excess(vp: float) -> float:
        return _through_distance(vp, u0, u1, A, J) - height

    previous = top
    for k in range(1, OVERSHOOT_GRID + 1):
        vp = -V if k == OVERSHOOT_GRID else top - span * (k / OVERSHOOT_GRID) ** 2
        if excess(vp) <= 0.0:
            if excess(vp) == 0.0:
                return vp, 0.0
            scale = max(abs(previous), abs(vp), 1e-300)
            return brentq(excess, vp, previous, xtol=1e-17 * scale, rtol=8.9e-16, maxiter=400), 0.0
        previous = vp
    return -V, excess(-V) / V


def _build(sign: float, u0: float, peak: float, u1: float, cruise: float, height: float, start_position: float, start_velocity: float,
           A: float, J: float) -> Phases:  # fmt: skip
    """Phases of the change u0 -> peak, cruise at peak, change peak -> u1 (oriented velocities; sign maps back)."""
    rise = 1.0 if peak >= u0 else -1.0
    fall = -1.0 if u1 <= peak else 1.0
    phases = []
    for change in (abs(peak - u0), abs(u1 - peak)):
        jerk_time, constant_time = _change(change, A, J) if change > ZERO_PHASE * max(abs(peak), abs(u0), abs(u1)) else (0.0, 0.0)
        phases.append((jerk_time, constant_time if constant_time > ZERO_PHASE * A / J else 0.0))
    cruise = cruise if cruise * abs(peak) > ZERO_PHASE * abs(height) else 0.0
    (first_jerk, first_constant), (second_jerk, second_constant) = phases
    durations = np.array([first_jerk, first_constant, first_jerk, cruise, second_jerk, second_constant, second_jerk])
    jerk = sign * J
    jerks = np.array([jerk * rise, 0.0, -(jerk * rise), 0.0, jerk * fall, 0.0, -(jerk * fall)])
    return Phases(durations=durations, jerks=jerks, start_position=float(start_position), start_velocity=float(start_velocity))


def _orient(start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit):
    """Checks and the oriented problem: (sign, height, u0, u1, v0, v1)."""
    _check_limits(velocity_limit, acceleration_limit, jerk_limit)
    for name, value in (("start_position", start_position), ("goal_position", goal_position)):
        if not math.isfinite(value):
            raise InvalidProblem(f"{name} must be a finite number (got {value!r})", loc=(name,))
    v0 = _check_boundary_velocity("start_velocity", float(start_velocity), velocity_limit)
    v1 = _check_boundary_velocity("goal_velocity", float(goal_velocity), velocity_limit)
    displacement = float(goal_position) - float(start_position)
    if displacement != 0.0:
        sign = math.copysign(1.0, displacement)
    else:
        sign = -1.0 if v0 + v1 > 0.0 else 1.0  # dq = 0: the side where the velocity change does not pass the goal
    return sign, sign * displacement, sign * v0, sign * v1, v0, v1


def minimum_time_profile(start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit) -> Phases:
    """The exact minimal-duration double-S profile from (start_position, start_velocity, 0) to (goal_position, goal_velocity, 0).

    Limits: |v| <= velocity_limit [units/s], |a| <= acceleration_limit [units/s^2], |j| <= jerk_limit [units/s^3].
    Rest to rest with goal == start the profile has zero duration; when the fastest velocity change alone would carry
    the joint past the goal it overshoots and returns. Raises InfeasibleProblem when a boundary velocity exceeds
    velocity_limit; InvalidProblem for non-positive or non-finite limits and positions."""
    sign, height, u0, u1, v0, v1 = _orient(
        start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit
    )
    A, J, V = float(acceleration_limit), float(jerk_limit), float(velocity_limit)
    if height == 0.0 and u0 == 0.0 and u1 == 0.0:
        return Phases(durations=np.zeros(7), jerks=sign * J * _PHASE_JERK_SIGNS, start_position=float(start_position), start_velocity=0.0)
    low = max(u0, u1, 0.0)
    needed = _through_distance(low, u0, u1, A, J)
    if needed > height + ROUNDING * max(abs(height), abs(needed), 1e-300):
        # the direct change passes the goal: overshoot and return (peak below min(u0, u1), a cruise at -V if need be)
        peak, cruise = _overshoot_peak(height, u0, u1, V, A, J)
        return _build(sign, u0, peak, u1, cruise, height, start_position, v0, A, J)
    at_limit = _through_distance(V, u0, u1, A, J)
    if at_limit <= height:
        peak, cruise = V, (height - at_limit) / V
    elif needed >= height:
        peak, cruise = low, 0.0
    else:
        peak, cruise = _peak_velocity(height, u0, u1, V, A, J), 0.0
    return _build(sign, u0, peak, u1, cruise, height, start_position, v0, A, J)


def _duration_at(cruise_velocity: float, height: float, u0: float, u1: float, A: float, J: float) -> tuple[float, float]:
    """(total duration, cruise duration) [s] of the changes u0 -> cruise_velocity -> u1 with the cruise covering the rest of height."""
    changes = _change_time(abs(cruise_velocity - u0), A, J) + _change_time(abs(u1 - cruise_velocity), A, J)
    cruise = (height - _through_distance(cruise_velocity, u0, u1, A, J)) / cruise_velocity
    return changes + cruise, cruise


def _too_short(duration, minimum, sign, height, u0, u1, V, A, J, profile) -> InfeasibleProblem:
    """The error for a duration below the minimum, naming the limit that would be needed."""
    head = f"duration {duration:.9g} s is shorter than the minimum {minimum:.9g} s for these limits"
    cruises = profile.durations[3] > 0.0
    free_peak = None
    if height > _through_distance(max(u0, u1, 0.0), u0, u1, A, J):
        bound = max(V, u0, u1)
        while _through_distance(bound, u0, u1, A, J) < height:
            bound *= 2.0
        free_peak = _peak_velocity(height, u0, u1, bound, A, J)
    if cruises and free_peak is not None and free_peak > V:
        free_duration = _duration_at(free_peak, height, u0, u1, A, J)[0]
        if duration >= free_duration:
            needed = brentq(lambda vp: _duration_at(vp, height, u0, u1, A, J)[0] - duration, V, free_peak, xtol=1e-15 * free_peak, rtol=8.9e-16)
            return InfeasibleProblem(f"{head}: velocity_limit {needed:.9g} would be needed (same acceleration and jerk limits)", loc=("duration",))
        minimum = free_duration
    if u0 == 0.0 and u1 == 0.0 and free_peak is not None:
        # rest to rest: the fastest unlimited-velocity profile, uniformly time-scaled by k, takes `duration`
        free = _build(1.0, 0.0, free_peak, 0.0, 0.0, height, 0.0, 0.0, A, J)
        k = free.duration() / duration
        return InfeasibleProblem(
            f"{head}: jerk_limit {J * k**3:.9g}, acceleration_limit {abs(free.peak_acceleration) * k * k:.9g} and velocity_limit "
            f"{abs(free.peak_velocity) * k:.9g} would be needed (the fastest profile uniformly time-scaled); the velocity limit alone cannot make it",
            loc=("duration",),
        )

    # boundary velocities: acceleration and jerk scaled together (A k^2, J k^3, the same velocity limit); the minimum
    # duration decreases as k grows, so k is a bracketed root when some k reaches the duration
    def shortest(k: float) -> float:
        return minimum_time_profile(0.0, sign * height, sign * u0, sign * u1, V, A * k * k, J * k**3).duration()

    high = 2.0
    while high < 1e6 and shortest(high) > duration:
        high *= 2.0
    if shortest(high) <= duration:
        k = brentq(lambda k: shortest(k) - duration, 1.0, high, xtol=1e-12, rtol=1e-12)
        return InfeasibleProblem(
            f"{head}: acceleration_limit {A * k * k:.9g} and jerk_limit {J * k**3:.9g} would be needed (same velocity_limit); the "
            "velocity limit alone cannot make it",
            loc=("duration",),
        )
    return InfeasibleProblem(f"{head}: even unbounded acceleration and jerk cannot make it within velocity_limit {V:.6g}", loc=("duration",))


def stretched_profile(fastest: Phases, *arguments) -> Phases:
    """profile_with_duration(*arguments) given the move's minimum-time profile `fastest` (not built again)."""
    return profile_with_duration(*arguments, fastest=fastest)


def profile_with_duration(
    start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit, duration, fastest=None
) -> Phases:
    """A double-S profile that takes exactly `duration` [s] (>= the minimum) within the limits, for time synchronization.

    The profile is: a minimal-time velocity change from v0 to a cruise velocity vc, a cruise at vc, a minimal-time
    change from vc to v1 (7 phases; jerk signs follow each change's direction). Its duration decreases strictly as
    vc grows (0 < vc <= the minimum-time peak), so vc is the bracketed root (scipy.optimize.brentq) of
    duration(vc) = duration. Covered: rest to rest, any duration >= the minimum (vc -> 0 makes it as long as asked);
    dq = 0 rest to rest: standing still for `duration`; boundary velocities: every duration down to vc's lower end
    of the connected range where the changes alone do not pass the goal (found on a 1% geometric grid of vc), and
    beyond it a cruise at any vc in [-V, V], backward included (_any_cruise); a duration no such profile takes
    is Ruckig's checked profile (_ruckig_profile), or when Ruckig does not take it either raises ShapeNotSupported naming the
    nearest durations built and Ruckig's duration. dq = 0 with v0 != v1 likewise.
    A duration below the minimum raises InfeasibleProblem naming the limit that would be needed."""
    sign, height, u0, u1, v0, v1 = _orient(
        start_position, goal_position, start_velocity, goal_velocity, velocity_limit, acceleration_limit, jerk_limit
    )
    A, J, V = float(acceleration_limit), float(jerk_limit), float(velocity_limit)
    duration = float(duration)
    if not (math.isfinite(duration) and duration >= 0.0):
        raise InvalidProblem(f"duration must be a finite number >= 0 (got {duration!r})", loc=("duration",))
    if fastest is None:
        fastest = minimum_time_profile(start_position, goal_position, start_velocity, goal_velocity, V, A, J)
    minimum = fastest.duration()
    if duration < minimum * (1.0 - ROUNDING):
        raise _too_short(duration, minimum, sign, height, u0, u1, V, A, J, fastest)
    if duration <= minimum * (1.0 + ROUNDING):
        return fastest
    if height == 0.0 and u0 == 0.0 and u1 == 0.0:
        durations = np.array([0.0, 0.0, 0.0, duration, 0.0, 0.0, 0.0])
        return Phases(durations=durations, jerks=sign * J * _PHASE_JERK_SIGNS, start_position=float(start_position), start_velocity=0.0)
    peak = max(fastest._state_list[3][1] * sign, 0.0)  # oriented velocity at the cruise (the minimum-time peak)
    if peak <= 0.0:  # the minimum-time profile overshoots and returns: a cruise at any velocity, either direction
        return _any_cruise(duration, minimum, sign, height, u0, u1, v0, v1, V, A, J, start_position)

    def excess(cruise_velocity: float) -> float:
        return _through_distance(cruise_velocity, u0, u1, A, J) - height

    if u0 == 0.0 and u1 == 0.0:
        cruise_velocity = rest_to_rest_cruise_velocity(height, A, J, duration)
        cruise = _duration_at(cruise_velocity, height, u0, u1, A, J)[1]
        return _build(sign, u0, cruise_velocity, u1, cruise, height, start_position, v0, A, J)
    upper, lower = peak, peak
    while lower == upper:
        candidate = lower * 0.99
        if candidate <= 1e-12 * peak:
            return _any_cruise(duration, minimum, sign, height, u0, u1, v0, v1, V, A, J, start_position)
        if excess(candidate) > 0.0:
            edge = lower if excess(lower) >= 0.0 else brentq(excess, candidate, lower, xtol=1e-17 * peak, rtol=8.9e-16)
            longest = _duration_at(edge, height, u0, u1, A, J)[0]
            if duration > longest:  # past this branch's longest: a slower or backward cruise elsewhere
                return _any_cruise(duration, minimum, sign, height, u0, u1, v0, v1, V, A, J, start_position)
            lower = edge
            break
        if _duration_at(candidate, height, u0, u1, A, J)[0] >= duration:
            lower = candidate
            break
        upper = lower = candidate
    cruise_velocity = brentq(
        lambda vc: _duration_at(vc, height, u0, u1, A, J)[0] - duration, lower, upper, xtol=1e-17 * peak, rtol=8.9e-16, maxiter=400
    )
    cruise = _duration_at(cruise_velocity, height, u0, u1, A, J)[1]
    return _build(sign, u0, cruise_velocity, u1, cruise, height, start_position, v0, A, J)


def _cruise_grid(velocity_limit: float) -> list[float]:
    """Cruise velocities of the scan of _any_cruise, per side [units/s]: from the limit down to 1e-9 of it, geometric near 0
    (where the duration grows without bound)."""
    linear = [velocity_limit * (1.0 - k / 48.0) for k in range(47)]
    geometric = [velocity_limit * 10.0 ** (-2.0 - 7.0 * k / 23.0) for k in range(24)]
    return linear + geometric


def _any_cruise(duration, minimum, sign, height, u0, u1, v0, v1, V, A, J, start_position) -> Phases:
    """A change u0 -> vc, a cruise at vc, a change vc -> u1 taking exactly `duration`, vc anywhere in [-V, V] (not 0): forward or
    backward (against the motion), with a cruise of (height - D(vc))/vc >= 0. Its duration
    T(|vc - u0|) + T(|u1 - vc|) + (height - D(vc))/vc grows without bound as vc -> 0 on the side where the cruise is positive,
    so long durations are always built; a duration between this shape's ranges is Ruckig's checked profile (_ruckig_profile), or
    when Ruckig does not take it either raises ShapeNotSupported naming the nearest durations it builds. The ranges are
    found on a scan of vc (_cruise_grid, each side; the edges where the cruise vanishes by brentq), the root by brentq."""

    def excess(vc: float) -> float:
        return height - _through_distance(vc, u0, u1, A, J)

    def total(vc: float) -> float:
        return _duration_at(vc, height, u0, u1, A, J)[0]

    tolerance = ROUNDING * max(abs(height), V * duration, 1e-300)
    below, above = -math.inf, math.inf  # the nearest durations built, for the message
    for side in (1.0, -1.0):
        points = []  # (vc, duration or None where the cruise would be negative)
        for magnitude in _cruise_grid(V):
            vc = side * magnitude
            points.append((vc, total(vc) if excess(vc) * side >= -tolerance else None))
        refined = [points[0]]
        for (a, ta), (b, tb) in zip(points, points[1:]):
            if (ta is None) != (tb is None):  # an edge between: the cruise vanishes there
                edge = brentq(excess, a, b, xtol=1e-17 * V, rtol=8.9e-16, maxiter=400)
                edge_total, edge_cruise = _duration_at(edge, height, u0, u1, A, J)
                refined.append((edge, edge_total - edge_cruise))
            refined.append((b, tb))
        for (a, ta), (b, tb) in zip(refined, refined[1:]):
            if ta is None or tb is None:
                continue
            if (ta - duration) * (tb - duration) <= 0.0:
                vc = (
                    a
                    if ta == duration
                    else b
                    if tb == duration
                    else brentq(lambda x: total(x) - duration, a, b, xtol=1e-17 * V, rtol=8.9e-16, maxiter=400)
                )
                cruise = _duration_at(vc, height, u0, u1, A, J)[1]
                if cruise >= -tolerance / V:
                    return _build(sign, u0, vc, u1, max(cruise, 0.0), height, start_position, v0, A, J)
            for t in (ta, tb):
                if t < duration:
                    below = max(below, t)
                else:
                    above = min(above, t)
    goal_position = float(start_position) + sign * height
    profile, ruckig_duration = _ruckig_profile(float(start_position), goal_position, v0, v1, V, A, J, duration)
    if profile is not None:
        return profile
    nearest = " and ".join(f"{t:.9g} s" for t in (below, above) if math.isfinite(t))
    ruckig_says = f"it gives {ruckig_duration:.9g} s instead" if ruckig_duration is not None else "it finds no profile"
    raise ShapeNotSupported(
        f"duration {duration:.9g} s: with start_velocity {v0:.6g} and goal_velocity {v1:.6g} no jerk-limited profile within these "
        f"limits takes exactly that long, neither with the shapes built here (change, cruise at one velocity, change) nor per Ruckig's "
        f"calculation too ({ruckig_says}); minimum {minimum:.9g} s, nearest durations built: {nearest or 'none'}; give a duration "
        "nearer one of those, other boundary velocities, or synchronization 'none'",
        loc=("duration",),
        details={"nearest_durations": [t for t in (below, above) if math.isfinite(t)], "ruckig_duration": ruckig_duration},
    )


def _ruckig_profile(start_position, goal_position, v0, v1, V, A, J, duration) -> tuple[Phases | None, float | None]:
    """A profile of exactly `duration` [s] from Ruckig (planner.profiles.ruckig_profile.ruckig_durations: its phases, end state
    polished), for durations the shapes built here miss: (checked Phases or None, Ruckig's duration or None). Checked, not
    trusted: the duration to CHECK_ROUNDING relative, the goal state to END_TOLERANCE, |v| <= V (breaks and interior
    extremes), |a| <= A by the phase values to CHECK_ROUNDING relative; a profile that fails any of them is None."""
    polished, jerks, found = ruckig_durations(start_position, goal_position, v0, v1, V, A, J, duration)
    if polished is None:
        return None, found
    phases = Phases(durations=np.array(polished), jerks=np.array(jerks), start_position=start_position, start_velocity=v0)
    scale = max(abs(start_position), abs(goal_position), abs(goal_position - start_position), 1e-300)
    q, v, a = phases._state_list[-1]
    ok = (
        abs(phases.duration() - duration) <= CHECK_ROUNDING * duration
        and abs(q - goal_position) <= END_TOLERANCE * scale
        and abs(v - v1) <= END_TOLERANCE * V
        and abs(a) <= END_TOLERANCE * A
        and abs(phases.peak_velocity) <= V * (1.0 + CHECK_ROUNDING)
        and abs(phases.peak_acceleration) <= A * (1.0 + CHECK_ROUNDING)
    )
    return (phases, found) if ok else (None, found)
