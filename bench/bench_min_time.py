"""Minimum-time methods compared: verified duration, the peer's raw duration, solve time, the verified and the
raw worst limit ratio (exact peaks) and whether the method keeps the planned path, per method and problem.

    .venv/bin/python bench/bench_min_time.py                      # both tables
    .venv/bin/python bench/bench_min_time.py --nlp                # the durations-NLP table only
    .venv/bin/python bench/bench_min_time.py --nlp "7x20 spline"  # its rows whose problem name contains this

Problems: seeds 000 (4-3-4), 001 (spline), 003 (quintic), 004 (via points) and a 7-joint, 20-knot spline.
Solve times are the median of REPEATS runs after one warm-up run (imports and plugin loads excluded).
Aim: optimized_durations within 10 % of TOPP-RA's duration on seed 001.

Then the durations-NLP table (optimized_durations as an IPOPT NLP): the seed 001 spline, a 2-joint 3-knot and two
2-joint 5-knot splines and the 7-joint 20-knot spline (fixed seeds), TOPP-RA at 1000 gridpoints vs the NLP
(durations, solve times, their ratios, the worst verified limit ratio), and two jerk-limited via-point
problems (degree 5, 7 joints x 10 and x 20 knots, Panda-like limits) against Ruckig per segment. Bars: duration
<= 1.05 x TOPP-RA on the velocity/acceleration problems, solve time <= 3 x TOPP-RA on the 7 x 20 problem,
duration <= Ruckig per segment on the jerk-limited ones. Latest figures and what limits them: bench/README.md
(met: seed 001 both settings, one 2 x 5 spline free, 7 x 20 solve time with the family's continuity; 7 x 20
spline 1.128 x / 1.065 x free, jerk-limited 1.38 x / 1.08-1.10 x free).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import problems  # noqa: E402
from planner.min_time import METHODS, min_time  # noqa: E402

REPEATS = 3


def seven_joint_spline() -> dict:
    rng = np.random.default_rng(7)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, 19)]))
    positions = np.cumsum(rng.uniform(-40, 40, (20, 7)), axis=0)
    return {
        "method": "cubic_spline",
        "times": times.round(3).tolist(),
        "positions": positions.round(2).tolist(),
        "limits": {"velocity": [100, 100, 120, 150, 180, 180, 200], "acceleration": [300, 300, 400, 500, 600, 600, 800]},
    }


PROBLEMS = {
    "seed000 4-3-4": problems.body("min-time-seed-000"),
    "seed001 spline": problems.body("min-time-seed-001"),
    "seed003 quintic": problems.body("min-time-seed-003"),
    "seed004 via": problems.body("min-time-seed-004"),
    "7-joint 20-knot spline": seven_joint_spline(),
}


def random_spline(seed: int, dof: int, knots: int, times=None) -> dict:
    """A cubic spline through a random walk (fixed seed), times 0.5..1.5 s apart unless given, per-joint limits."""
    rng = np.random.default_rng(seed)
    if times is None:
        times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, knots - 1)])).round(3).tolist()
    positions = np.cumsum(rng.uniform(-1, 1, (knots, dof)), axis=0).round(4)
    limits = {"velocity": rng.uniform(0.5, 2, dof).round(3).tolist(), "acceleration": rng.uniform(1, 5, dof).round(3).tolist()}
    return {"method": "cubic_spline", "times": list(times), "positions": positions.tolist(), "limits": limits}


PANDA_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_LIMITS = {
    "velocity": [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
    "acceleration": [15, 7.5, 10, 12.5, 15, 20, 20],
    "jerk": [7500, 3750, 5000, 6250, 7500, 10000, 10000],
}


def panda_waypoints(knots: int, seed: int) -> dict:
    """Degree-5 via points through random Panda configurations (20..80 % of each joint's range), Panda's limits."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, knots - 1)])).round(3)
    positions = PANDA_LOWER + (PANDA_UPPER - PANDA_LOWER) * rng.uniform(0.2, 0.8, (knots, 7))
    return {"method": "via_points", "degree": 5, "times": times.tolist(), "positions": positions.round(4).tolist(), "limits": PANDA_LIMITS}


NLP_PROBLEMS = {
    "seed001 spline": (problems.body("min-time-seed-001"), "toppra"),
    "2x3 spline": (random_spline(15, 2, 3, times=[0, 0.821, 1.786]), "toppra"),
    "2x5 spline a": (random_spline(16, 2, 5), "toppra"),
    "2x5 spline b": (random_spline(17, 2, 5), "toppra"),
    "7x20 spline": (seven_joint_spline(), "toppra"),
    "7x10 via5 jerk": (panda_waypoints(10, 10), "ruckig"),
    "7x20 via5 jerk": (panda_waypoints(20, 20), "ruckig"),
}
"""The durations-NLP table's problems and the peer each one is measured against."""
JERK_WALL_TIME_S = 15.0
"""max_wall_time_s of the jerk-limited problems (the cap): their NLPs take seconds (one run each after the warm-up)."""


def nlp_table(only: str | None = None) -> None:
    """The NLP against TOPP-RA (velocity/acceleration) or Ruckig per segment (jerk): durations, times, ratios, bars;
    each problem with the family's own continuity and with free_knot_states (only: the problems whose name has it)."""
    header = (
        f"{'problem':<17}{'free':<6}{'peer':<8}{'peer s':>9}{'peer ms':>9}{'start s':>9}{'NLP s':>9}{'NLP ms':>9}{'dur ratio':>10}"
        f"{'time ratio':>11}{'NLP ratio':>12}{'iters':>6}  C   status"
    )
    print("optimized_durations (IPOPT NLP) vs TOPP-RA at 1000 gridpoints / Ruckig per segment")
    print(header)
    print("-" * len(header))
    bars = []
    for name, (body, peer) in NLP_PROBLEMS.items():
        if only is not None and only not in name:
            continue
        for free in (False, True):
            options = {"free_knot_states": free, **({"max_wall_time_s": JERK_WALL_TIME_S} if peer == "ruckig" else {})}
            request = {**body, "methods": ["uniform_scaling", peer, "optimized_durations"], "optimized_durations": options}
            min_time(request)  # warm-up: the NLP's structure is built once and cached
            runs = [min_time(request) for _ in range(REPEATS if peer == "toppra" else 1)]
            m = runs[-1]["methods"]
            entry, theirs = m["optimized_durations"], m[peer]
            ours_ms = statistics.median(r["methods"]["optimized_durations"]["solve_time_s"] for r in runs) * 1e3
            peer_ms = statistics.median(r["methods"][peer]["solve_time_s"] for r in runs) * 1e3
            duration, reference = entry.get("duration"), theirs.get("duration")
            ratio = duration / reference if duration and reference else None
            print(
                f"{name:<17}{str(free):<6}{peer:<8}{_cell(reference, 9, 4)}{peer_ms:9.1f}{_cell(entry.get('start_duration'), 9, 4)}"
                f"{_cell(duration, 9, 4)}{ours_ms:9.1f}{_cell(ratio, 10, 4)}{ours_ms / peer_ms:11.2f}{_cell(entry.get('max_limit_ratio'), 12, 9)}"
                f"{entry.get('iterations', 0):>6}  {entry.get('continuity', '-'):<4}{entry['status']} {entry.get('solver_status', entry.get('solver', ''))}"
            )
            bars.append((name, free, peer, ratio, ours_ms / peer_ms))
    print()
    for name, free, peer, ratio, time_ratio in bars:
        bar = 1.0 if peer == "ruckig" else 1.05
        line = f"bar {name} (free_knot_states {free}): duration / {peer} = " + (
            f"{ratio:.4f} (<= {bar}: {ratio <= bar})" if ratio else "- (no peer answer)"
        )
        if name.startswith("7x20 spline"):
            line += f"; solve time / {peer} = {time_ratio:.2f} (<= 3: {time_ratio <= 3})"
        print(line)


def _cell(value, width: int, digits: int) -> str:
    return f"{value:{width}.{digits}f}" if isinstance(value, (int, float)) and not isinstance(value, bool) else f"{'-':>{width}}"


def main() -> int:
    if "--nlp" in sys.argv[1:]:
        rest = [a for a in sys.argv[1:] if a != "--nlp"]
        nlp_table(rest[0] if rest else None)
        return 0
    for body in PROBLEMS.values():  # warm-up: imports, first toppra/ruckig calls
        min_time(body)
    header = (
        f"{'problem':<24}{'method':<21}{'status':<15}{'duration s':>11}{'raw s':>9}{'/ uniform':>10}{'solve ms':>10}"
        f"{'max ratio':>11}{'raw ratio':>11}  same_path"
    )
    print(header)
    print("-" * len(header))
    aim = None
    for name, body in PROBLEMS.items():
        runs = [min_time(body) for _ in range(REPEATS)]
        result = runs[-1]
        uniform = result["methods"]["uniform_scaling"].get("duration")
        for method in METHODS:
            entry = result["methods"][method]
            seconds = statistics.median(r["methods"][method]["solve_time_s"] for r in runs)
            duration = entry.get("duration", entry.get("duration_ignoring_jerk"))
            print(
                f"{name:<24}{method:<21}{entry['status']:<15}{_cell(duration, 11, 4)}{_cell(entry.get('raw_duration'), 9, 4)}"
                f"{_cell(duration / uniform if duration and uniform else None, 10, 4)}{seconds * 1e3:10.2f}"
                f"{_cell(entry.get('max_limit_ratio'), 11, 5)}{_cell(entry.get('raw_max_limit_ratio'), 11, 5)}  {entry['same_path']}"
            )
            toppra = result["methods"]["toppra"].get("duration")
            if name.startswith("seed001") and method == "optimized_durations" and duration and toppra:
                aim = duration / toppra
        print(f"{'':<24}fastest: {result['fastest']}, fastest along the planned path: {result['fastest_same_path']}")
        print()
    if aim is not None:
        print(f"aim: optimized_durations / toppra (certified) on seed 001 = {aim:.4f} (within 10 %: {abs(aim - 1) <= 0.10})")
    print()
    nlp_table()
    return 0


if __name__ == "__main__":
    sys.exit(main())
