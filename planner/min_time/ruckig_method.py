"""Ruckig: jerk-limited time-optimal motion between kinematic states (a different path from the plan's).

- ``state_to_state``: start state -> goal state of the plan, directly (point-to-point; vias ignored).
- ``per_segment``: through every planned knot in turn, targets = the plan's knot positions, velocities and
  accelerations; the duration is the sum of the segment durations. If a planned knot state exceeds the
  velocity or acceleration limit (a plan too fast for its limits), the knot states of the uniformly scaled
  plan (same path, v / k and a / k^2, inside the limits) are used instead, with a note.
- Jerk: ``limits.jerk``, or unlimited when absent: ruckig 0.19 accepts max_jerk = inf and then plans
  acceleration-limited (second-order) profiles, where target accelerations cannot be imposed
  (the profile reaches each target with the acceleration it has).
- Never ``intermediate_positions`` (the community build calls a cloud API for it). Ruckig raises
  RuckigError (and ValueError for code -101) and does not check list lengths: lengths are checked here.
"""
from __future__ import annotations

import numpy as np

from ..trajectory import PiecewisePolynomial

VERIFY_SAMPLES_PER_SEGMENT = 200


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


def _exceeds(values: np.ndarray, limit: np.ndarray) -> bool:
    return bool(np.any(np.abs(values) > limit * (1 + 1e-9)))


def run(request, trajectory: PiecewisePolynomial, scaled: PiecewisePolynomial | None):
    """Entry {status, duration, mode, segment_durations, max_limit_ratio} and the profile (callable) or None."""
    limits = request.limit_arrays
    mode = request.ruckig_mode
    if "velocity" not in limits or "acceleration" not in limits:
        return {"status": "not_applicable", "mode": mode, "message": "ruckig needs both velocity and acceleration limits"}, None
    import ruckig

    dof = trajectory.dof
    max_velocity, max_acceleration = limits["velocity"], limits["acceleration"]
    max_jerk = limits.get("jerk", np.full(dof, np.inf))
    notes = [] if "jerk" in limits else ["no jerk limit: unlimited (max_jerk = inf), acceleration-limited profiles; target accelerations are not imposed"]
    source = trajectory
    position, velocity, acceleration = (source.knot_values(r) for r in (0, 1, 2))
    if mode == "per_segment" and (_exceeds(velocity, max_velocity) or _exceeds(acceleration, max_acceleration)):
        if scaled is None:
            return {"status": "failed", "mode": mode, "message": "planned knot states exceed the limits and no uniformly scaled plan is available"}, None
        source = scaled
        position, velocity, acceleration = (source.knot_values(r) for r in (0, 1, 2))
        notes.append("planned knot velocities/accelerations exceed the limits: the uniformly scaled plan's knot states are the targets")
    # a scaled knot state sits exactly on a limit; ruckig rejects one ulp above: keep targets just inside
    velocity = np.clip(velocity, -max_velocity * (1 - 1e-12), max_velocity * (1 - 1e-12))
    acceleration = np.clip(acceleration, -max_acceleration * (1 - 1e-12), max_acceleration * (1 - 1e-12))
    if mode == "state_to_state":
        states = [0, len(position) - 1]
    else:
        states = list(range(len(position)))
    pieces, durations = [], []
    for a, b in zip(states[:-1], states[1:]):
        start = (position[a], velocity[a], acceleration[a])
        target = (position[b], velocity[b], acceleration[b])
        profile, duration = _calculate(ruckig, start, target, max_velocity, max_acceleration, max_jerk, dof)
        pieces.append(profile)
        durations.append(duration)
    profile = _Chained(pieces, durations, trajectory.start_time)
    ratio = profile.limit_ratio(limits)
    entry = {"status": "ok", "duration": float(sum(durations)), "mode": mode, "segment_durations": durations, "max_limit_ratio": ratio}
    if notes:
        entry["notes"] = notes
    return entry, profile


class _Chained:
    """Ruckig trajectories one after another on the plan's clock: __call__(t (T,), order) -> (T, dof), order <= 2."""

    def __init__(self, pieces, durations, start_time: float):
        self.pieces, self.start_time = pieces, start_time
        self.ends = start_time + np.cumsum(durations)
        self.starts = np.concatenate([[start_time], self.ends[:-1]])

    def __call__(self, t, order: int = 0) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        dof = self.pieces[0].degrees_of_freedom
        out = np.empty((t.size, dof))
        index = np.clip(np.searchsorted(self.ends, t, side="left"), 0, len(self.pieces) - 1)
        for k, (i, time) in enumerate(zip(index.tolist(), t.tolist())):
            local = min(max(time - self.starts[i], 0.0), self.pieces[i].duration)
            out[k] = self.pieces[i].at_time(local)[order]
        return out

    def limit_ratio(self, limits: dict) -> float:
        """Worst sampled |velocity| / limit and |acceleration| / limit (ruckig's profiles are exact piecewise cubics)."""
        times = np.concatenate([np.linspace(s, e, VERIFY_SAMPLES_PER_SEGMENT) for s, e in zip(self.starts, self.ends)])
        ratio = 0.0
        for quantity, order in (("velocity", 1), ("acceleration", 2)):
            ratio = max(ratio, float(np.max(np.abs(self(times, order)) / limits[quantity])))
        return ratio
