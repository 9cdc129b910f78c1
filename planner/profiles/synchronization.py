"""Synchronization of one-joint profiles across joints, and their assembly into one PiecewisePolynomial.

A profile kind (``ProfileKind``: trapezoidal or double-S) gives, for one joint, the minimum-time profile and a
profile of exactly a given duration, each a phases object with ``breaks()`` (k+1,) [s] from 0 and
``coefficients()`` (k, n) in the local power basis of each phase. Synchronization:

- ``time``: every joint takes the slowest joint's minimum time T (or the body's duration), each re-profiled
  to take exactly T within its own limits (not scaled). With boundary velocities a duration may be blocked
  for a joint (it arrives too early, and reversing takes longer): T then moves to the first duration every
  joint can take.
- ``phase``: the joints move on the straight joint-space line q = q0 + (q1 - q0) s(t): one profile s(t) from 0
  to 1 with the normalized limits min_j limit_j / |q1_j - q0_j| (the joint with the largest normalized
  requirement sets each), and boundary s-velocities v_j / (q1_j - q0_j), which must be the same for every
  moving joint (collinear), and 0 for the joints that do not move.
- ``none``: each joint at its own minimum time, holding its goal after (its end velocity must be 0).

The trajectory's breaks are the union of every joint's phase boundaries (phases shorter than 1e-12 of the
duration merge), each joint's polynomial restricted to each piece.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InfeasibleProblem, InvalidProblem, ShapeNotSupported
from ..trajectory import PiecewisePolynomial
from . import kernels

BLOCKED_SEARCH_STEPS = 200
FAST = frozenset({("velocity", "acceleration"), ("velocity", "acceleration", "jerk")})
"""The limit sets of the profile kinds with a compiled rest-to-rest kernel (planner.profiles.kernels.rest_to_rest)."""
"""The profile kinds with compiled closed forms of the rest-to-rest, time-synchronized, minimum-time case
(planner.profiles.kernels)."""
UNBUILT = (InfeasibleProblem, ShapeNotSupported)
"""The errors of a one-joint profile that a synchronization may step around (another common duration)."""


@dataclass(frozen=True)
class ProfileKind:
    """name: the family's; quantities: the limits it uses, in order; minimum_time(q0, q1, v0, v1, *limits)
    and with_duration(q0, q1, v0, v1, *limits, duration): one joint's phases (raise InfeasibleProblem)."""

    name: str
    quantities: tuple[str, ...]
    minimum_time: Callable
    with_duration: Callable
    stretch: Callable | None = None
    """stretch(fastest, q0, q1, v0, v1, *limits, duration): with_duration given the joint's minimum-time phases (not rebuilt)."""


@dataclass(frozen=True)
class JointPhases:
    """One joint's motion: breaks (k+1,) absolute [s], coefficients (k, n) local power basis per phase."""

    breaks: np.ndarray
    coefficients: np.ndarray


def _absolute(phases, start_time: float, width: int) -> JointPhases:
    rows = getattr(phases, "rows", None)
    if rows is not None:  # plain floats: two array constructions
        breaks, coefficients = rows()
        if len(coefficients[0]) < width:
            coefficients = [row + [0.0] * (width - len(row)) for row in coefficients]
        return JointPhases(np.array([start_time + t for t in breaks]) if start_time else np.array(breaks), np.array(coefficients))
    c = np.asarray(phases.coefficients(), dtype=float)
    padded = np.zeros((c.shape[0], width))
    padded[:, : c.shape[1]] = c
    return JointPhases(start_time + np.asarray(phases.breaks(), dtype=float), padded)


def synchronize(kind: ProfileKind, positions, start_velocity, end_velocity, limits: list[np.ndarray], synchronization: str,
                duration: float | None, start_time: float, width: int):  # fmt: skip
    """Per-joint profiles through positions (N, dof), synchronized leg by leg: (trajectory, info).

    Each leg from positions[k] to positions[k + 1] is a point-to-point motion; the joints stop at every via
    (start_velocity (dof,) applies to the first leg, end_velocity (dof,) to the last). limits: one (dof,)
    array per kind.quantities; duration: of the single leg (N = 2) or None; width: coefficients per phase
    (3 trapezoidal, 4 double-S). info: {"synchronization", "minimum_durations" (legs, dof) each joint's own
    minimum time per leg [s] (phase: the line's), "arrival_times" (N,) when each position is reached [s],
    "binding_phases"}, and from the compiled rest-to-rest path "known": {"peaks", "knot_states", "bound"}, what it
    knows exactly (planner.families.family.Solution's fields; not the response's). Raises InvalidProblem /
    InfeasibleProblem naming the joint and the rule."""
    positions = np.asarray(positions, dtype=float)
    if duration is None and (positions == positions[0]).all() and not np.any(start_velocity) and not np.any(end_velocity):
        return standstill(positions[0], start_time, width, synchronization, positions.shape[0])
    if synchronization == "time" and duration is None and positions.shape[0] == 2 and kind.quantities in FAST:
        fast = _fast_rest_to_rest(kind, positions, start_velocity, end_velocity, limits, start_time, width)
        if fast is not None:
            return fast
    legs, dof = positions.shape[0] - 1, positions.shape[1]
    rest = np.zeros(dof)
    joints, minimum, time = None, [], start_time
    arrivals = [start_time]
    for k in range(legs):
        v0 = np.asarray(start_velocity, dtype=float) if k == 0 else rest
        v1 = np.asarray(end_velocity, dtype=float) if k == legs - 1 else rest
        if legs > 1 and duration is None and (positions[k] == positions[k + 1]).all() and not v0.any() and not v1.any():
            arrivals.append(time)
            continue  # a repeated via: nothing to do there
        leg, shortest = synchronized_joints(kind, positions[k], positions[k + 1], v0, v1, limits, synchronization, duration, time, width)
        minimum.append([float(x) for x in shortest])
        time = float(leg[0].breaks[-1])
        arrivals.append(time)
        if joints is None:
            joints = leg
        else:  # the leg starts where the previous one ended: its first break is that end
            joints = [JointPhases(np.concatenate([a.breaks, b.breaks[1:]]), np.vstack([a.coefficients, b.coefficients])) for a, b in zip(joints, leg)]
    if joints is None:
        raise InvalidProblem("no joint moves (start equals goal, at rest): give a duration", loc=("positions",))
    trajectory = assemble(joints, width)
    info = {
        "synchronization": synchronization,
        "minimum_durations": minimum,
        "arrival_times": arrivals,
        "binding_phases": binding_phases(joints, dict(zip(kind.quantities, (np.asarray(x, dtype=float) for x in limits)))),
    }
    return trajectory, info


def standstill(position: np.ndarray, start_time: float, width: int, synchronization: str, count: int = 2):
    """The minimum-time motion that does not move (every position the same, at rest): 0 s, as Ruckig answers. One
    constant segment of zero length at start_time (breaks [t0, t0]; planner.trajectory reads a zero-length segment
    as a constant), so every derivative, peak and sample is 0 and its one sample instant is t0. (trajectory, info) as
    synchronize's; count: the positions given (the arrival times repeat t0)."""
    dof = position.shape[0]
    coefficients = np.zeros((1, dof, width))
    coefficients[0, :, 0] = position
    trajectory = PiecewisePolynomial(np.array([start_time, start_time]), coefficients)
    info = {
        "synchronization": synchronization,
        "minimum_durations": [[0.0] * dof] * (count - 1),
        "arrival_times": [start_time] * count,
        "binding_phases": [],
    }
    return trajectory, info


def _fast_rest_to_rest(kind: ProfileKind, positions: np.ndarray, start_velocity, end_velocity, limits, start_time: float, width: int):
    """synchronize's answer from planner.profiles.kernels (rest to rest, time-synchronized, minimum time), or None."""
    if np.asarray(start_velocity).any() or np.asarray(end_velocity).any():
        return None
    bounds = np.array(limits, dtype=float)  # (k, dof)
    found = kernels.rest_to_rest(float(start_time), positions[0], positions[1], bounds)
    if found is None or found[3].shape[2] != width:  # (the families' widths are their profiles' own: never)
        return None
    minimum, target, knots, coefficients, degrees, states, bound, joints, quantities, starts, ends, peaks = found
    trajectory = PiecewisePolynomial(knots, coefficients, None if (degrees == width - 1).all() else degrees)
    info = {
        "synchronization": "time",
        "minimum_durations": [minimum.tolist()],
        "arrival_times": [start_time, trajectory.end_time],
        "binding_phases": _binding_records(joints, quantities, starts, ends),
        "known": {"peaks": peaks, "knot_states": states, "bound": bound},
    }
    return trajectory, info


def synchronized_joints(kind: ProfileKind, start, goal, start_velocity, end_velocity, limits: list[np.ndarray], synchronization: str,
                        duration: float | None, start_time: float, width: int):  # fmt: skip
    """One leg, start -> goal (dof,) each: (per-joint JointPhases on a common [start_time, end], each joint's own
    minimum time (dof,) [s] (phase: the line's))."""
    dof = len(start)
    q0, q1, v0, v1 = (np.asarray(x, dtype=float) for x in (start, goal, start_velocity, end_velocity))
    limit = [np.asarray(x, dtype=float) for x in limits]
    arguments = [(float(q0[j]), float(q1[j]), float(v0[j]), float(v1[j]), *(float(x[j]) for x in limit)) for j in range(dof)]
    if synchronization == "phase":
        joints, minimum = _phase(kind, q0, q1, v0, v1, limit, duration, start_time, width)
    else:
        if duration is None:
            own = [_joint(j, kind.minimum_time, arguments[j]) for j in range(dof)]
            minimum = [p.duration() for p in own]
        else:
            own = [None] * dof
            minimum = [_own_minimum(kind, arguments[j]) for j in range(dof)]
        target = duration if duration is not None or synchronization == "none" else max(minimum)
        if target is not None:
            built = [
                p
                if p is not None and p.duration() == target
                else _try(kind.with_duration, (*arguments[j], target))
                if p is None or kind.stretch is None
                else _try(kind.stretch, (p, *arguments[j], target))
                for j, p in enumerate(own)
            ]
            blocked = [j for j, p in enumerate(built) if isinstance(p, UNBUILT)]
            if blocked and duration is None:  # boundary velocities block the slowest time for a joint: the first common one
                target = _common_duration(kind, arguments, target, blocked)
                built = [
                    p if p is not None and p.duration() == target else _joint(j, kind.with_duration, (*arguments[j], target))
                    for j, p in enumerate(own)
                ]
            elif blocked:
                error = built[blocked[0]]
                raise type(error)(f"joint {blocked[0]}: {error.message}", loc=error.errors[0]["loc"]) from None
            own = built
        joints = [_absolute(p, start_time, width) for p in own]
        if target is not None:
            for p in joints:
                p.breaks[-1] = start_time + target  # the duration exactly, not a sum of phases
        end = max(float(p.breaks[-1]) for p in joints)
        if end <= start_time:
            raise InvalidProblem("no joint moves (start equals goal, at rest): give a duration", loc=("positions",))
        for j, p in enumerate(joints):
            if p.breaks[-1] < end:
                if v1[j] != 0.0:
                    raise InvalidProblem(
                        f"synchronization 'none': joint {j} finishes at {float(p.breaks[-1])!r} s, before the slowest joint, with end "
                        f"velocity {float(v1[j])!r}; it can only hold its goal at rest: give end_velocity 0 for it, or synchronization 'time'",
                        loc=("synchronization",),
                    )
                hold = np.zeros((1, width))
                hold[0, 0] = q1[j]
                joints[j] = JointPhases(np.append(p.breaks, end), np.vstack([p.coefficients, hold]))
    return joints, minimum


def _own_minimum(kind: ProfileKind, args: tuple) -> float:
    try:
        return kind.minimum_time(*args).duration()
    except InfeasibleProblem:
        return math.nan


def _joint(j: int, build: Callable, args: tuple):
    """build(*args) for joint j, its errors naming the joint."""
    try:
        return build(*args)
    except UNBUILT as error:
        raise type(error)(f"joint {j}: {error.message}", loc=error.errors[0]["loc"] if error.errors else ()) from None


def _try(build: Callable, args: tuple):
    """build(*args), or the InfeasibleProblem / ShapeNotSupported it raises."""
    try:
        return build(*args)
    except UNBUILT as error:
        return error


def _fits(kind: ProfileKind, args: tuple, duration: float) -> bool:
    return not isinstance(_try(kind.with_duration, (*args, duration)), UNBUILT)


def _common_duration(kind: ProfileKind, arguments: list[tuple], slowest: float, blocked: list[int]) -> float:
    """The least duration >= slowest that every joint can take exactly (boundary velocities block some)."""
    target = slowest
    for _ in range(len(arguments) + 1):
        if not blocked:
            return target
        j = blocked[0]
        args = arguments[j]
        low, high = target, target
        for _ in range(BLOCKED_SEARCH_STEPS):  # walk out of the blocked interval, then bisect back to its end
            high = high * 1.25 + 1e-300
            if _fits(kind, args, high):
                break
            low = high
        else:
            raise ShapeNotSupported(
                f"joint {j} cannot take {target!r} s or any longer duration within its limits with these boundary velocities (a slower "
                "motion would have to overshoot and come back): no time-synchronized profile; use synchronization 'none' or other "
                "boundary velocities",
                loc=("synchronization",),
            )
        for _ in range(200):
            middle = 0.5 * (low + high)
            if middle in (low, high):
                break
            low, high = (low, middle) if _fits(kind, args, middle) else (middle, high)
        target = high
        blocked = [i for i in range(len(arguments)) if not _fits(kind, arguments[i], target)]
    return target


def _phase(kind: ProfileKind, q0, q1, v0, v1, limit, duration, start_time: float, width: int):
    """Phase synchronization (module docstring): (joint phases, [the line's minimum time] * dof)."""
    dq = q1 - q0
    moving = dq != 0.0
    for j in np.flatnonzero(~moving).tolist():
        if v0[j] != 0.0 or v1[j] != 0.0:
            raise InvalidProblem(
                f"synchronization 'phase': joint {j} does not move (start equals goal) but has a non-zero boundary velocity; on the "
                "straight joint-space line its velocity is 0: give it 0, or synchronization 'time'",
                loc=("synchronization",),
            )
    if not moving.any():
        if duration is None:
            raise InvalidProblem("no joint moves (start equals goal, at rest): give a duration", loc=("positions",))
        hold = np.zeros((1, width))
        still = []
        for j in range(len(q0)):
            row = hold.copy()
            row[0, 0] = q0[j]
            still.append(JointPhases(np.array([start_time, start_time + duration]), row))
        return still, [0.0] * len(q0)
    else:
        ratios = []
        for name, v in (("start_velocity", v0), ("end_velocity", v1)):
            r = v[moving] / dq[moving]
            spread = float(np.max(np.abs(r - r[0])))
            if spread > 1e-9 * max(float(np.max(np.abs(r))), 1e-300):
                raise InvalidProblem(
                    f"synchronization 'phase' needs the boundary velocities on the straight joint-space line (collinear with goal - start): "
                    f"{name} / (goal - start) differs across the joints ({', '.join(f'{x:.6g}' for x in r.tolist())}); give proportional "
                    "velocities, or synchronization 'time'",
                    loc=(name,),
                )
            ratios.append(float(r[0]))
        s_limits = [float(np.min(x[moving] / np.abs(dq[moving]))) for x in limit]
    args = (0.0, 1.0, ratios[0], ratios[1], *s_limits)
    if duration is None:
        line = _joint_line(kind.minimum_time, args)
        shortest = line.duration()
    else:
        line = _joint_line(kind.with_duration, (*args, duration))
        shortest = _own_minimum(kind, args) if moving.any() else math.nan
    s = _absolute(line, start_time, width)
    if duration is not None:
        s.breaks[-1] = start_time + duration
    joints = []
    for j in range(len(q0)):
        c = s.coefficients * dq[j]
        c[:, 0] += q0[j]
        joints.append(JointPhases(s.breaks, c))
    return joints, [shortest] * len(q0)


def _joint_line(build: Callable, args: tuple):
    try:
        return build(*args)
    except UNBUILT as error:
        raise type(error)(f"the joint-space line (synchronization 'phase', normalized limits): {error.message}", loc=error.errors[0]["loc"]) from None


def assemble(joints: list[JointPhases], width: int) -> PiecewisePolynomial:
    """One PiecewisePolynomial from per-joint phases on [start, end] (the same for every joint): the union of
    their breaks, each joint's phase polynomial shifted to each piece (planner.profiles.kernels.shift_to_pieces) and
    normalized by its length (c_k h^k; a piece's degree the highest power any joint uses, at least 1)."""
    start, end = float(joints[0].breaks[0]), float(joints[0].breaks[-1])
    phases = max(p.coefficients.shape[0] for p in joints)
    dof = len(joints)
    breaks = np.empty((dof, phases + 1))  # a joint with fewer phases: zero-length ones at the end
    table = np.zeros((dof, phases, width))
    for j, p in enumerate(joints):
        k = p.coefficients.shape[0]
        breaks[j, : k + 1] = p.breaks
        breaks[j, k + 1 :] = p.breaks[-1]
        table[j, :k] = p.coefficients
    knots, local = kernels.shift_to_pieces(start, end, breaks, table)
    h = knots[1:] - knots[:-1]
    c = local.transpose(2, 1, 0)  # (width, dof, m), power-first
    c *= (h ** _exponents(width)[:, None])[:, None, :]  # normalized time: c_k h^k
    coefficients = np.ascontiguousarray(c.transpose(2, 1, 0))  # (m, dof, width)
    used = c.any(axis=1)  # (width, m): the powers each piece uses
    if used[width - 1].all():  # every piece of the full degree
        return PiecewisePolynomial(knots, coefficients)
    degrees = np.maximum(width - 1 - used[::-1].argmax(axis=0), 1)
    return PiecewisePolynomial(knots, coefficients, degrees=degrees)


@lru_cache(maxsize=8)
def _exponents(width: int) -> np.ndarray:
    """(width,) 0.0, 1.0, ..., width - 1."""
    return np.arange(float(width))


def binding_phases(joints: list[JointPhases], limits: dict[str, np.ndarray]) -> list[dict]:
    """The phases over which a limit binds, whole: {joint, quantity, start_time, end_time} [s], constant velocity,
    acceleration or jerk at its limit (within planner.limits.LIMIT_TOLERANCE), at most MAX_BINDING_PHASES, by joint
    then time. A phase of non-zero jerk can bind only the jerk, one of zero jerk and non-zero acceleration only the
    acceleration, a cruise only the velocity (the limits are > 0); neighbouring phases binding the same quantity are
    one. The rule is planner.profiles.kernels.binding_phases (compiled), on the joints' phases padded to one table
    (zero-length phases bind nothing)."""
    phases = max(p.coefficients.shape[0] for p in joints)
    width = max(p.coefficients.shape[1] for p in joints)
    breaks = np.empty((len(joints), phases + 1))
    rows = np.zeros((len(joints), phases, width))
    for j, p in enumerate(joints):
        k, n = p.coefficients.shape
        breaks[j, : k + 1] = p.breaks
        breaks[j, k + 1 :] = p.breaks[-1]
        rows[j, :k, :n] = p.coefficients
    return _binding_records(*kernels.binding_phases(breaks, rows, _binding_limits(limits, len(joints))))


BINDING_QUANTITIES = ("velocity", "acceleration", "jerk")


def _binding_limits(limits: dict[str, np.ndarray], dof: int) -> np.ndarray:
    """(3, dof) the velocity, acceleration and jerk limits, inf where not limited."""
    table = np.full((3, dof), math.inf)
    for row, quantity in enumerate(BINDING_QUANTITIES):
        if quantity in limits:
            table[row] = limits[quantity]
    return table


def _binding_records(joints: np.ndarray, quantities: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> list[dict]:
    """planner.profiles.kernels.binding_phases' arrays as the response's dicts."""
    names = BINDING_QUANTITIES
    return [
        {"joint": j, "quantity": names[q], "start_time": a, "end_time": b}
        for j, q, a, b in zip(joints.tolist(), quantities.tolist(), starts.tolist(), ends.tolist())
    ]


def trajectory_binding_phases(trajectory: PiecewisePolynomial, limits: dict[str, np.ndarray]) -> list[dict]:
    """binding_phases of an assembled trajectory (e.g. uniformly time-scaled): its pieces as each joint's phases, their
    normalized coefficients c_k back to the local power basis c_k / h^k; limits: {quantity: (dof,)}."""
    h = trajectory.intervals
    width = trajectory.coefficients.shape[2]
    local = trajectory.coefficients / (h[:, None, None] ** np.arange(width)[None, None, :])
    return binding_phases([JointPhases(trajectory.breaks, local[:, j, :]) for j in range(trajectory.dof)], limits)
