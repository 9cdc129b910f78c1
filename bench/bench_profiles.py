"""Point-to-point profile benchmarks: the trapezoidal and double_s families through ``planner.solve`` against
Ruckig ``calculate`` for the same joints, boundary states and limits, in the same run, timed interleaved.

    .venv/bin/python bench/bench_profiles.py

- 7-joint time-synchronized double-S (V, A, J) / Ruckig with the same limits: bar <= 50x, aim <= 10x;
- 7-joint time-synchronized trapezoidal (V, A) / Ruckig with an unlimited jerk (max_jerk = inf: its
  second-order profiles): reported with the same bar.
Each line also checks that both give the same duration (to 1e-9, relative). Ours is the whole plan: the
body's validation, the closed-form profiles, their synchronization, the PiecewisePolynomial, its exact peaks,
the limit check and the uniform time-scaling report; Ruckig's is its calculation alone.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import ruckig

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import planner  # noqa: E402
from bench.bench_core import ratio  # noqa: E402

START = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
GOAL = [0.9, -0.3, -0.4, -1.8, 0.3, 1.9, 1.6]
VELOCITY = [1.0875, 1.0875, 1.0875, 1.0875, 1.305, 1.305, 1.305]
ACCELERATION = [6.0, 3.0, 4.0, 5.0, 6.0, 8.0, 8.0]
JERK = [150.0, 75.0, 100.0, 125.0, 150.0, 200.0, 200.0]


def peer(jerk):
    """A Ruckig calculation of the same motion (a fresh input, as a request would make it): (call, its duration)."""
    dof = len(START)
    otg, trajectory = ruckig.Ruckig(dof), ruckig.Trajectory(dof)

    def calculate():
        parameters = ruckig.InputParameter(dof)
        parameters.current_position, parameters.target_position = START, GOAL
        parameters.max_velocity, parameters.max_acceleration, parameters.max_jerk = VELOCITY, ACCELERATION, jerk
        otg.calculate(parameters, trajectory)
        return trajectory.duration

    return calculate


def main():
    cases = [
        ("7-joint double_s, time sync, plan / Ruckig calculate (V, A, J)", {"method": "double_s", "jerk": JERK}, JERK),
        ("7-joint trapezoidal, time sync, plan / Ruckig calculate (V, A, jerk unlimited)", {"method": "trapezoidal"}, [math.inf] * 7),
    ]
    print(f"{'measure':<84} {'ratio':>7} {'ours':>10} {'peer':>10} {'bar':>6} {'aim':>6}")
    met = True
    for name, options, jerk in cases:
        limits = {"velocity": VELOCITY, "acceleration": ACCELERATION}
        if "jerk" in options:
            limits["jerk"] = options["jerk"]
        body = {"method": options["method"], "positions": [START, GOAL], "limits": limits}
        calculate = peer(jerk)
        ours_duration, peer_duration = planner.solve(body).duration, calculate()
        same = abs(ours_duration - peer_duration) <= 1e-9 * peer_duration
        r, a, b = ratio(lambda body=body: planner.solve(body).limits_check, calculate)
        ok = same and r <= 50
        met &= ok
        verdict = ("bar met" if r <= 50 else "BAR MISSED") + ("" if same else f"; DURATIONS DIFFER: {ours_duration!r} vs {peer_duration!r}")
        print(f"{name:<84} {r:7.1f} {a * 1e3:8.3f}ms {b * 1e3:8.4f}ms {50:6.1f} {10:6.1f} {verdict}")
    if not met:
        raise SystemExit(1)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
