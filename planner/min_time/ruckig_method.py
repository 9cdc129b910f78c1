"""Ruckig: jerk-limited time-optimal motion between kinematic states (a different path from the plan's).

- ``state_to_state``: start state -> goal state of the plan, directly (point-to-point; vias ignored).
- ``per_segment``: through every planned knot in turn, targets = the plan's knot positions, velocities and
  accelerations; the duration is the sum of the segment durations. If a planned knot state exceeds the
  velocity or acceleration limit (a plan too fast for its limits), the knot states of the uniformly scaled
  plan (same path, v / k and a / k^2, inside the limits) are used instead, with a note.
- Jerk: ``limits.jerk``, or unlimited when absent: ruckig 0.19 accepts max_jerk = inf and then plans
  acceleration-limited (second-order) profiles, where target accelerations cannot be imposed
  (the profile reaches each target with the acceleration it has).
- Units: ruckig sees the problem in the normalized units of ``normalization`` (its tolerances are absolute:
  1e-8 on the reached position, 1e-12 on the limits), and its durations are multiplied back; each segment in
  its own power-of-two unit of time besides, about its planned duration (``_segment_profile``; why: docs/
  design-decisions.md, "Ruckig is rebuilt and checked too"); where no unit gives a profile the failure names the
  segment and says whether its target state is reachable under the jerk limit (``_jerk_unreachable``) or
  ruckig's calculation failed.
- Verification, exact: ruckig's profiles are piecewise cubics (constant jerk per phase: up to 2 brake phases,
  7 profile phases, then constant acceleration until the synchronized duration, as ``at_time`` evaluates
  them). They are rebuilt here from ``Trajectory.profiles`` (phase durations, jerks and phase start states)
  as one PiecewisePolynomial; the profile must start at each start state, be continuous and reach each
  target position and velocity (and acceleration with a jerk limit) within ``REACH_TOLERANCE`` of the
  joint's scale, and its exact peaks give ``max_limit_ratio``. A profile over a limit is certified by
  uniform time scaling when the scaled profile still reaches its targets (rest states, or an excess within
  the tolerance); otherwise the method fails and says why.
- Never ``intermediate_positions`` (the community build calls a cloud API for it). Ruckig raises
  RuckigError (and ValueError for code -101) and does not check list lengths: lengths are checked here.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..errors import SolverFailure
from ..families import FAMILIES
from ..limits import DERIVATIVE_NAMES, ratio_within, within
from ..trajectory import PiecewisePolynomial
from .method import MethodContext, MethodResult, MinTimeMethod
from .normalization import certification_factor, limit_ratios


class RuckigOptions(BaseModel):
    """Ruckig options."""

    model_config = ConfigDict(extra="forbid")
    mode: Literal["state_to_state", "per_segment"] | None = Field(
        None,
        description="state_to_state: start state to goal state directly; per_segment: through every planned knot with the "
        "plan's knot velocities and accelerations as targets. Default: state_to_state for one move between two states "
        "(quintic; trapezoidal and double_s between two positions), per_segment otherwise.",
    )


def mode(request) -> str:
    """The request's Ruckig mode: as given, else state_to_state for one move between two states (the family's
    ``one_move`` flag), per_segment otherwise."""
    if request.ruckig.mode:
        return request.ruckig.mode
    return "state_to_state" if FAMILIES[request.method].one_move(request) else "per_segment"


REACH_TOLERANCE = 1e-6
"""Largest |reached - target| position and velocity (and acceleration), relative to the joint's scale in
normalized units (1, and the target's magnitude when larger); ruckig's own checks are 1e-8 absolute there."""
SHORTEST_PIECE = 1e-13
"""Pieces shorter than this (relative to the whole profile) are absorbed by the piece before."""


def _as_list(name: str, values: np.ndarray, dof: int) -> list[float]:
    values = np.asarray(values, dtype=float).ravel()
    if values.size != dof:
        raise ValueError(f"ruckig input {name} has {values.size} values for {dof} joints")
    return values.tolist()


def _calculate(ruckig, start: tuple, target: tuple, max_velocity, max_acceleration, max_jerk, dof: int):
    """One ruckig calculation: start/target are (position, velocity, acceleration) (dof,) arrays."""
    parameters = ruckig.InputParameter(dof)
    parameters.current_position = _as_list("current_position", start[0], dof)
    parameters.current_velocity = _as_list("current_velocity", start[1], dof)
    parameters.current_acceleration = _as_list("current_acceleration", start[2], dof)
    parameters.target_position = _as_list("target_position", target[0], dof)
    parameters.target_velocity = _as_list("target_velocity", target[1], dof)
    parameters.target_acceleration = _as_list("target_acceleration", target[2], dof)
    parameters.max_velocity = _as_list("max_velocity", max_velocity, dof)
    parameters.max_acceleration = _as_list("max_acceleration", max_acceleration, dof)
    parameters.max_jerk = _as_list("max_jerk", max_jerk, dof)
    generator = ruckig.Ruckig(dof)
    trajectory = ruckig.Trajectory(dof)
    result = generator.calculate(parameters, trajectory)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise RuntimeError(f"ruckig returned {result}")
    duration = float(trajectory.duration)
    if not np.isfinite(duration):
        raise RuntimeError(f"ruckig returned a non-finite duration {duration!r}")
    return trajectory, duration


SEGMENT_EXPONENT_TRIES = (0, -1, 1, -2, 2, -3, 3)
"""Offsets from a segment's own time exponent tried in turn when ruckig finds no profile there (its tolerances are
absolute: a profile it misses in one power-of-two unit of time it often finds in a neighbouring one)."""
RUCKIG_ERRORS = (RuntimeError, ValueError)


def _segment_profile(ruckig, segment: int, start: tuple, target: tuple, limits: tuple, dof: int, planned_s: float):
    """(per joint (phases, 5) rows [start, p, v, a, j], duration) of one segment's profile, in normalized units.

    Ruckig sees the segment in its own unit of time, 2^k with k the exponent of the planned segment duration
    planned_s (normalized), so that the segment lasts O(1) there whatever its share of the whole motion: v 2^k,
    a 4^k, j 8^k (exact, powers of two), and its rows and duration are scaled back exactly. Where ruckig finds no
    profile, the neighbouring units (SEGMENT_EXPONENT_TRIES) are tried; SolverFailure names the segment when none
    gives one."""
    max_velocity, max_acceleration, max_jerk = limits
    base = int(np.frexp(planned_s)[1]) if np.isfinite(planned_s) and planned_s > 0 else 0
    errors = []
    for offset in SEGMENT_EXPONENT_TRIES:
        k = base + offset
        scaled_start = (start[0], np.ldexp(start[1], k), np.ldexp(start[2], 2 * k))
        scaled_target = (target[0], np.ldexp(target[1], k), np.ldexp(target[2], 2 * k))
        try:
            profile, duration = _calculate(
                ruckig, scaled_start, scaled_target, np.ldexp(max_velocity, k), np.ldexp(max_acceleration, 2 * k), np.ldexp(max_jerk, 3 * k), dof
            )
        except (*RUCKIG_ERRORS, ruckig.RuckigError) as error:
            errors.append((k, str(error).strip().split("\n")[0].strip() or type(error).__name__))
            continue
        exponents = np.array([k, 0, -k, -2 * k, -3 * k])  # [start time, p, v, a, j] back to the normalized units
        return [np.ldexp(r, exponents) for r in _phases(profile, duration)], float(np.ldexp(duration, k))
    unreachable = _jerk_unreachable(target, max_velocity, max_jerk)
    why = (
        f"its target state cannot be reached under the jerk limit: {unreachable}"
        if unreachable
        else "its start and target states are within the limits and reachable under the jerk limit, so this is ruckig's own calculation failing"
    )
    raise SolverFailure(
        f"ruckig finds no profile for segment {segment} (knot {segment} to {segment + 1}) in any of {len(errors)} units of time "
        f"2^{base + min(SEGMENT_EXPONENT_TRIES)}..2^{base + max(SEGMENT_EXPONENT_TRIES)} (normalized): {errors[0][1]}; {why}"
    )


def _jerk_unreachable(target: tuple, max_velocity: np.ndarray, max_jerk: np.ndarray) -> str | None:
    """Why a target state (position, velocity, acceleration) (dof,) cannot be arrived at under the limits, or None:
    arriving with acceleration a took at least |a| / j_max of it, so the velocity just before was at most
    v - a |a| / (2 j_max) (normalized units); outside the velocity limit, no jerk-limited profile arrives there."""
    velocity, acceleration = np.asarray(target[1], dtype=float), np.asarray(target[2], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        before = velocity - acceleration * np.abs(acceleration) / (2 * max_jerk)
    bad = np.flatnonzero(np.abs(np.where(np.isfinite(before), before, velocity)) > max_velocity)
    if not bad.size:
        return None
    j = int(bad[0])
    return (
        f"joint {j} arrives with velocity {velocity[j]:.9g} and acceleration {acceleration[j]:.9g}, so it moved at "
        f"{before[j]:.9g} just before, beyond the velocity limit {max_velocity[j]:.9g} (normalized units)"
    )


def knot_targets(chosen: str, trajectory, scaled, normalization):
    """(positions, velocities, accelerations (N, dof) at every planned knot, their times (N,), note or None) in
    normalized units: the plan's knot states, or the uniformly scaled plan's where the plan's exceed the velocity or
    acceleration limit, kept just inside the limits; or why there are none (a str)."""
    limits = normalization.limits
    max_velocity, max_acceleration = limits["velocity"], limits["acceleration"]
    source, note = normalization.motion(trajectory), None
    position, velocity, acceleration = (source.knot_values(r) for r in (0, 1, 2))
    if chosen == "per_segment" and (_exceeds(velocity, max_velocity) or _exceeds(acceleration, max_acceleration)):
        if scaled is None:
            return "planned knot states exceed the limits and no uniformly scaled plan is available"
        source = normalization.motion(scaled)
        position, velocity, acceleration = (source.knot_values(r) for r in (0, 1, 2))
        note = "planned knot velocities/accelerations exceed the limits: the uniformly scaled plan's knot states are the targets"
    # a scaled knot state sits exactly on a limit; ruckig rejects one ulp above: keep targets just inside
    velocity = np.clip(velocity, -max_velocity * (1 - 1e-12), max_velocity * (1 - 1e-12))
    acceleration = np.clip(acceleration, -max_acceleration * (1 - 1e-12), max_acceleration * (1 - 1e-12))
    return position, velocity, acceleration, source.breaks, note


def segment_profiles(targets: np.ndarray, limits: dict, planned_times: np.ndarray) -> tuple[list, list]:
    """Ruckig from each target state to the next: targets (3, K, dof) positions, velocities, accelerations;
    limits {quantity: (dof,)} (velocity and acceleration, jerk or unlimited); planned_times (K,) the planned
    instants of the targets (each segment's unit of time). All normalized. Returns (per segment the rows of
    _segment_profile, durations (K - 1,))."""
    import ruckig

    dof = targets.shape[2]
    bounds = (limits["velocity"], limits["acceleration"], limits.get("jerk", np.full(dof, np.inf)))
    pieces, durations = [], []
    for segment in range(targets.shape[1] - 1):
        rows, duration = _segment_profile(
            ruckig,
            segment,
            tuple(targets[:, segment]),
            tuple(targets[:, segment + 1]),
            bounds,
            dof,
            planned_times[segment + 1] - planned_times[segment],
        )
        pieces.append(rows)
        durations.append(duration)
    return pieces, durations


def _exceeds(values: np.ndarray, limit: np.ndarray) -> bool:
    return not bool(np.all(within(values, limit)))


def run(context: MethodContext) -> MethodResult:
    """Entry {status, duration, raw_duration, mode, segment_durations, max_limit_ratio} and the verified
    profile in the request's units (a PiecewisePolynomial), or None."""
    request, trajectory, scaled, normalization = context.request, context.trajectory, context.baseline, context.normalization
    limits = normalization.limits
    chosen = mode(request)
    if "velocity" not in limits or "acceleration" not in limits:
        return MethodResult({"status": "not_applicable", "mode": chosen, "message": "ruckig needs both velocity and acceleration limits"})
    jerk_limited = "jerk" in limits
    notes = [] if jerk_limited else ["no jerk limit: unlimited (max_jerk = inf), acceleration-limited profiles; target accelerations are not imposed"]
    targets = knot_targets(chosen, trajectory, scaled, normalization)
    if isinstance(targets, str):
        return MethodResult({"status": "failed", "mode": chosen, "message": targets})
    position, velocity, acceleration, knot_times, note = targets
    if note:
        notes.append(note)
    states = [0, len(position) - 1] if chosen == "state_to_state" else list(range(len(position)))
    targets = np.stack([position[states], velocity[states], acceleration[states]])  # (3, K, dof)
    pieces, durations = segment_profiles(targets, limits, knot_times[states])
    motion, ends = _piecewise_cubic(pieces, durations)
    entry = {"mode": chosen, "raw_duration": normalization.duration(motion.duration)}
    reason = _reach_error(motion, ends, targets, jerk_limited)
    if reason:
        return MethodResult({"status": "failed", **entry, "message": f"ruckig's profile does not reach its targets: {reason}"})
    raw_ratios = limit_ratios(motion, limits)
    k = certification_factor(raw_ratios)  # 1 when every ratio is within the tolerance already
    if k > 1:
        worst = max(raw_ratios, key=raw_ratios.get)
        motion, ends = motion.scale_time(k), ends * k
        reason = _reach_error(motion, ends, targets, jerk_limited)
        if reason:
            return MethodResult(
                {
                    "status": "failed",
                    **entry,
                    "raw_max_limit_ratio": raw_ratios[worst],
                    "message": f"ruckig's profile exceeds the {worst} limit by {100 * (raw_ratios[worst] - 1):.3g} % (exact check), and "
                    f"scaling its time to certify it misses its targets: {reason}",
                }
            )
        notes.append(
            f"ruckig's profile exceeds the {worst} limit by {100 * (raw_ratios[worst] - 1):.3g} % (exact check): its time is scaled by {k:.9g}"
        )
    ratio = normalization.limit_ratio(motion)
    if not ratio_within(ratio):
        return MethodResult(
            {"status": "failed", **entry, "max_limit_ratio": ratio, "message": f"the certified profile is still {ratio:.6g} x a limit (exact check)"}
        )
    entry = {
        "status": "ok",
        "duration": normalization.duration(motion.duration),
        **entry,
        "segment_durations": [normalization.duration(k * d) for d in durations],
        "max_limit_ratio": ratio,
        "raw_max_limit_ratio": max(raw_ratios.values()),
    }
    if notes:
        entry["notes"] = notes
    return MethodResult(entry, normalization.restore(motion))


METHOD = MinTimeMethod(
    "ruckig",
    run,
    summary="Ruckig jerk-limited time-optimal motion (state to state, or per segment through the planned knots); it leaves the planned path",
    Options=RuckigOptions,
    same_path=False,
    through_knots=lambda context: mode(context.request) == "per_segment" or context.trajectory.segment_count == 1,
    details=lambda entry: [entry["mode"]] if "mode" in entry else [],
    colour="#d62728",
)


def _phases(profile, duration: float) -> list[np.ndarray]:
    """Per joint, the (phases, 5) rows [start time, p, v, a, j] of one ruckig Trajectory as at_time evaluates it:
    brake phases, the 7 profile phases (those of non-zero length), then constant acceleration from the
    profile's end state until the synchronized duration."""
    out = []
    for p in profile.profiles[0]:
        rows, t = [], 0.0
        brake = p.brake
        if brake.duration > 0:
            brake_t, brake_p, brake_v, brake_a, brake_j = brake.t, brake.p, brake.v, brake.a, brake.j
            for i in range(2):
                if brake_t[i] > 0:
                    rows.append((t, brake_p[i], brake_v[i], brake_a[i], brake_j[i]))
                    t += brake_t[i]
            t = brake.duration
        phase_t, phase_p, phase_v, phase_a, phase_j = p.t, p.p, p.v, p.a, p.j
        start, elapsed = t, 0.0
        for i in range(7):
            if phase_t[i] > 0:
                rows.append((start + elapsed, phase_p[i], phase_v[i], phase_a[i], phase_j[i]))
                elapsed += phase_t[i]
        t = start + elapsed
        if t < duration or not rows:  # time synchronization left this joint early: constant acceleration
            rows.append((min(t, duration), phase_p[7], phase_v[7], phase_a[7], 0.0))
        out.append(np.array(rows, dtype=float))
    return out


def _piecewise_cubic(segments: list, durations: list) -> tuple[PiecewisePolynomial, np.ndarray]:
    """One PiecewisePolynomial from t = 0 of ruckig segments one after another, and the (K,) segment end times.

    segments: per ruckig segment, per joint the (phases, 5) rows [start, p, v, a, j]. Each piece is the cubic
    p + v h l + a h^2 l^2 / 2 + j h^3 l^3 / 6, l in [0, 1], its start state integrated from the joint's phase
    start exactly as ruckig's at_time does, and h the piece's length between its float breaks (so that a
    short phase late in a long chain keeps its derivatives). Pieces shorter than SHORTEST_PIECE of the total
    (a phase boundary of one joint a rounding error away from another's) are absorbed by the piece before."""
    segment_of, local_starts, states, global_starts = [], [], [], []
    offset = 0.0
    for k, (joints, duration) in enumerate(zip(segments, durations)):
        cuts = np.unique(np.concatenate([rows[:, 0] for rows in joints] + [[0.0, duration]]))
        cuts = cuts[(cuts >= 0) & (cuts < duration)]
        if cuts.size == 0:  # a zero-length segment (the target is the start): nothing to add
            offset += duration
            continue
        middle = 0.5 * (cuts + np.append(cuts[1:], duration))
        state = np.empty((cuts.size, len(joints), 4))
        for j, rows in enumerate(joints):
            index = np.clip(rows[:, 0].searchsorted(middle, side="right") - 1, 0, len(rows) - 1)
            dt = cuts - rows[index, 0]
            p, v, a, jerk = rows[index, 1], rows[index, 2], rows[index, 3], rows[index, 4]
            state[:, j] = np.stack([p + dt * (v + dt * (a / 2 + dt * jerk / 6)), v + dt * (a + dt * jerk / 2), a + dt * jerk, jerk], axis=1)
        segment_of.append(np.full(cuts.size, k))
        local_starts.append(cuts)
        states.append(state)
        global_starts.append(offset + cuts)
        offset += duration
    if not states:
        raise SolverFailure("ruckig returned zero-length profiles only")
    starts, state = np.concatenate(global_starts), np.concatenate(states)
    lengths = np.diff(np.append(starts, offset))
    keep = lengths > SHORTEST_PIECE * offset
    keep[0] = True
    starts, state = starts[keep], state[keep]
    breaks = np.append(starts, offset)
    h = np.diff(breaks)[:, None]
    coefficients = np.stack([state[..., 0], state[..., 1] * h, state[..., 2] * h * h / 2, state[..., 3] * h**3 / 6], axis=2)
    return PiecewisePolynomial(breaks, coefficients), np.cumsum(durations)


def _reach_error(motion: PiecewisePolynomial, ends: np.ndarray, targets: np.ndarray, jerk_limited: bool) -> str | None:
    """Why the chained profile misses its states (start, every segment end; (3, K, dof) targets), or None.

    Compared at each segment's end from the left (the piece that ends there) and at each start from the right."""
    orders = 3 if jerk_limited else 2
    names = DERIVATIVE_NAMES[:3]
    index = np.clip(motion.breaks.searchsorted(ends, side="left") - 1, 0, motion.segment_count - 1)
    tau = (ends - motion.breaks[index]) / motion.intervals[index]
    reached_end = motion._evaluate(index, tau, orders)  # (orders, K-1, dof), the piece that ends there
    starts = np.concatenate([[motion.start_time], ends[:-1]])
    index = np.clip(motion.breaks.searchsorted(starts, side="right") - 1, 0, motion.segment_count - 1)
    tau = np.clip((starts - motion.breaks[index]) / motion.intervals[index], 0.0, 1.0)
    reached_start = motion._evaluate(index, tau, orders)  # the piece that starts there
    for r in range(orders):
        for reached, wanted, where in ((reached_start[r], targets[r, :-1], "start"), (reached_end[r], targets[r, 1:], "end")):
            error = np.abs(reached - wanted)
            allowed = REACH_TOLERANCE * np.maximum(1.0, np.abs(wanted))
            bad = np.argwhere(error > allowed)
            if bad.size:
                k, j = (int(x) for x in bad[0])
                return (
                    f"segment {k} {where}, joint {j}: {names[r]} {float(reached[k, j]):.9g} instead of {float(wanted[k, j]):.9g} (normalized units)"
                )
    return None
