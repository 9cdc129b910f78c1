"""The timing law s(t): a one-joint problem of an existing family, solved by ``planner.solve``.

| law | family | s(t) |
|---|---|---|
| quintic (line default) | quintic | 0 -> 1 on [t0, t0 + T], boundary ds/dt and d2s/dt2 (default 0: rest to rest) |
| cubic | cubic_spline (two knots) | 0 -> 1, boundary ds/dt (accelerations follow) |
| linear | cubic_spline with ds/dt = 1/T at both ends | (t - t0) / T exactly: constant speed |
| spline (waypoints) | cubic_spline through (t_i, s_i) | C2, boundary ds/dt (default 0), free at the waypoints |

Seed 002: a quintic from ds/dt = 0.5 to rest in T = 2 s is s(tau) = 3 tau^5 - 7 tau^4 + 4 tau^3 + tau.
Boundary speeds are given as ``{"path": ds/dt}``, ``{"linear": m/s}`` or ``{"angular": rad/s}`` along the
path (converted with |dp/ds| and |d(angle)/ds| at that end); when several are given they must agree, as the
seed requires of V / |B - A| and Omega / (alpha_B - alpha_A).

``TimedPath(path, law).at(times)`` is the timed task motion r(s(t)) with its derivatives in t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InvalidProblem
from ..families.cubic_spline import FAMILY as CUBIC_SPLINE
from ..families.quintic import FAMILY as QUINTIC
from ..plan import solve
from ..trajectory import PiecewisePolynomial

SPEED_AGREEMENT = 1e-9
"""Relative: boundary speeds given in several forms must give the same ds/dt."""


def path_rate(speed, path, s: float, field: str) -> float:
    """ds/dt [1/s] of a boundary speed model (path / linear / angular) at path parameter s."""
    rates = {}
    if speed.path is not None:
        rates["path"] = speed.path
    for kind, per_s in (("linear", path.linear_rate), ("angular", path.angular_rate)):
        value = getattr(speed, kind)
        if value is None:
            continue
        rate = per_s(s)
        if rate <= 0:
            if value != 0:
                raise InvalidProblem(
                    f"{field}.{kind} = {value!r} but the path has no {kind} motion there ({'length' if kind == 'linear' else 'rotation'} 0): "
                    f"give {field}.path (ds/dt) or the other speed",
                    loc=(field, kind),
                )
            rates[kind] = 0.0
        else:
            rates[kind] = value / rate
    values = list(rates.values())
    first = values[0]
    for kind, rate in rates.items():
        if abs(rate - first) > SPEED_AGREEMENT * max(abs(rate), abs(first), 1e-300):
            shown = ", ".join(f"{k}: ds/dt = {v:.12g}" for k, v in rates.items())
            raise InvalidProblem(
                f"{field}: the speeds disagree on the path rate ({shown}); a velocity consistent with the task needs the same ds/dt "
                "from each (seed 002: V / |B - A| = Omega / (alpha_B - alpha_A)); give one of them",
                loc=(field, kind),
            )
    return first


def duration_of(timing, path) -> float:
    """T [s]: ``timing.duration``, or for the linear law the path's length / linear speed or angle / angular speed."""
    if timing.duration is not None:
        return timing.duration
    speed = timing.speed
    kind = "linear" if speed.linear is not None else "angular"
    value = abs(getattr(speed, kind))
    extent = path.length if kind == "linear" else path.angle
    if not extent > 0:
        raise InvalidProblem(
            f"timing.speed.{kind}: the path has no {'length' if kind == 'linear' else 'rotation'} to cover at that speed; give timing.duration",
            loc=("timing", "speed", kind),
        )
    return extent / value


def timing_law(timing, path) -> tuple[PiecewisePolynomial, dict]:
    """(s(t), description): the timing law of a validated request's ``timing`` along ``path`` (LinePath or
    WaypointsPath); description: {"law", "start_time", "duration", "start_rate", "end_rate", "body"} with the
    one-joint body given to planner.solve."""
    law = timing.law or ("spline" if path.kind == "waypoints" else "quintic")
    start_rate = 0.0 if timing.start_speed is None else path_rate(timing.start_speed, path, 0.0, "timing.start_speed")
    end_rate = 0.0 if timing.end_speed is None else path_rate(timing.end_speed, path, 1.0, "timing.end_speed")
    if path.kind == "waypoints":
        times = path.times
        body = {
            "method": CUBIC_SPLINE.name,
            "times": times.tolist(),
            "positions": path.knots.tolist(),
            "start_velocity": start_rate,
            "end_velocity": end_rate,
        }
    else:
        t0 = timing.start_time
        duration = duration_of(timing, path)
        times = [t0, t0 + duration]
        if law == "quintic":
            body = {
                "method": QUINTIC.name,
                "times": times,
                "start": {"position": 0.0, "velocity": start_rate, "acceleration": timing.start_path_acceleration},
                "goal": {"position": 1.0, "velocity": end_rate, "acceleration": timing.end_path_acceleration},
            }
        else:
            if law == "linear":
                start_rate = end_rate = 1.0 / (times[1] - times[0])
            body = {"method": CUBIC_SPLINE.name, "times": times, "positions": [0.0, 1.0], "start_velocity": start_rate, "end_velocity": end_rate}
    law_plan = solve(body, time_scaling="none")
    trajectory = law_plan.trajectory
    if law == "linear":  # exactly linear: the solve leaves rounding in the quadratic and cubic terms
        coefficients = np.zeros_like(trajectory.coefficients)
        coefficients[:, :, 1] = 1.0
        trajectory = PiecewisePolynomial(trajectory.breaks, coefficients)
    description = {
        "law": law,
        "start_time": trajectory.start_time,
        "duration": trajectory.duration,
        "start_rate": float(trajectory(trajectory.start_time, 1)[0]),
        "end_rate": float(trajectory(trajectory.end_time, 1)[0]),
        "body": body,
    }
    return trajectory, description


@dataclass(frozen=True)
class TimedPath:
    """A task path (LinePath or WaypointsPath) timed by a law s(t) (a one-joint PiecewisePolynomial)."""

    path: object
    law: PiecewisePolynomial

    def at(self, times: np.ndarray):
        """The timed task motion (TaskSamples, derivatives in t) at instants (K,) [s]."""
        values = self.law.evaluate_orders(times, 3)  # (3, K, 1)
        s, rate, acceleration = values[0][:, 0], values[1][:, 0], values[2][:, 0]
        return self.path.evaluate(s).timed(rate, acceleration)

    def time_scaled(self, factor: float) -> TimedPath:
        """The same path with t' = t0 + factor (t - t0) (the r-th derivatives divided by factor^r)."""
        return TimedPath(self.path, self.law.scale_time(factor))
