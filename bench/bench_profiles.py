"""Point-to-point profile benchmarks: the trapezoidal and double_s families through ``planner.solve`` against
Ruckig ``calculate`` for the same joints, boundary states and limits, in the same run, timed interleaved.

    .venv/bin/python bench/bench_profiles.py

- 7-joint time-synchronized double-S (V, A, J) / Ruckig with the same limits: bar <= 50x, aim <= 10x;
- 7-joint time-synchronized trapezoidal (V, A) / Ruckig with an unlimited jerk (max_jerk = inf: its
  second-order profiles): reported with the same bar.
Each line also checks that both give the same duration (to 1e-9, relative). Ours is the whole plan: the
body's validation, the closed-form profiles, their synchronization, the PiecewisePolynomial, its exact peaks,
the knot states, the binding phases, the limit check and the uniform time-scaling report; Ruckig's is its
calculation alone. The compiled kernels (planner.profiles.kernels) are loaded (or compiled, ~10 s the first time on
a machine) by planner.warm_up() before anything is timed.

    .venv/bin/python bench/bench_profiles.py --stages

also times each stage of the plan alone against the same Ruckig call (validation without the profiles, the
profiles and their PiecewisePolynomial, the exact peaks, the knot states with the body's values, the time
scaling report with the limit check), to show where the time goes.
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
    planner.warm_up()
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
    if "--stages" in sys.argv:
        stages(cases)
    if not met:
        raise SystemExit(1)


def stages(cases):
    """Each stage of planner.solve alone, against the same Ruckig call (interleaved, as the totals)."""
    print(f"\n{'stage (ours alone / Ruckig calculate)':<84} {'ratio':>7} {'ours':>10}")
    for name, options, jerk in cases:
        stage_lines(name, options, jerk)


def stage_lines(name, options, jerk):
    """The stage lines of one case."""
    from planner import analysis
    from planner.families import FAMILIES
    from planner.plan import Plan, exact_states, parse_problem

    limits = {"velocity": VELOCITY, "acceleration": ACCELERATION, **({"jerk": options["jerk"]} if "jerk" in options else {})}
    body = {"method": options["method"], "positions": [START, GOAL], "limits": limits}
    problem, calculate = parse_problem(body), peer(jerk)
    solution = FAMILIES[problem.method].solve(problem)
    trajectory, solver = solution.trajectory, solution.solver
    plan = Plan(problem, trajectory, solver, peak_lists=solution.peaks)
    peak_lists, knots = plan.peak_lists, plan.knot_states
    model = type(problem)
    profiles = model.plan_profiles

    def validation_only():
        model.plan_profiles = lambda self: (trajectory, solver)  # the body's checks without the profiles
        try:
            return parse_problem(body)
        finally:
            model.plan_profiles = profiles

    def scaling_and_check():
        analysis.time_scaling(trajectory, peak_lists, knots, problem.limit_arrays, applied=False, position=None)
        return analysis.limits_check(peak_lists, problem.limit_arrays, None)

    parts = {
        "validation (pydantic, without the profiles)": validation_only,
        "profiles, synchronization, PiecewisePolynomial, binding phases, exact peaks": problem.plan_profiles,
        "(generic exact peaks: roots of the next derivative, every piece; not run)": lambda: analysis.peaks(trajectory),
        "knot states with the body's values written in": lambda: exact_states(problem, trajectory, solution.knot_states),
        "time scaling report and limit check": scaling_and_check,
        "whole plan (planner.solve, limits_check)": lambda: planner.solve(body).limits_check,
    }
    print(f"{name.split(',')[0]} ({trajectory.segment_count} pieces)")
    for label, call in parts.items():
        r, a, _ = ratio(call, calculate)
        print(f"  {label:<82} {r:7.1f} {a * 1e3:8.3f}ms")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
