"""Planning-core benchmarks: each figure is a ratio to a peer doing the same work in the same run.

    .venv/bin/python bench/bench_core.py
    .venv/bin/python bench/bench_core.py --against c224685

The machine is shared and noisy, so every line times ours and the peer interleaved, and reports the
median of several repeats of the best-of-N loop time. The bars, aims and latest figures are in bench/README.md;
seed 001's is held against scipy doing the same work, with the bare CubicSpline evaluations shown beside it
(bench/README.md, "Which peer for seed 001"). Lines without a bar are shown for reference.

``--against COMMIT`` also runs the barred seed-sized cases on COMMIT's tree (``git archive COMMIT`` exported to
/tmp/old_COMMIT, git state untouched) in a subprocess with the same interpreter, interleaved with this tree's runs
case by case, and prints, best of 3 rounds: case, ours, peer, ratio, ratio at COMMIT.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

ROOT = Path(__file__).resolve().parents[1]
WORKER = "--worker"
"""``bench_core.py --worker TREE``: time the seed-sized cases with TREE's planner, one case per line asked on stdin."""
sys.path.insert(0, sys.argv[sys.argv.index(WORKER) + 1] if WORKER in sys.argv else str(ROOT))

import planner  # noqa: E402
from tests.seeds import SEED_000, SEED_001  # noqa: E402


def per_call(function, budget_s=0.25):
    """Seconds per call: best of 5 batches sized to ~budget_s/5 each."""
    function()
    start = time.perf_counter()
    function()
    once = max(time.perf_counter() - start, 1e-7)
    loops = max(1, int(budget_s / 5 / once))
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(loops):
            function()
        best = min(best, (time.perf_counter() - start) / loops)
    return best


def ratio(ours, peer, repeats=5, budget_s=0.25):
    """Median over repeats of ours/peer, each pair timed back to back; returns (ratio, ours_s, peer_s)."""
    pairs = [(per_call(ours, budget_s), per_call(peer, budget_s)) for _ in range(repeats)]
    r = statistics.median(a / b for a, b in pairs)
    return r, statistics.median(a for a, _ in pairs), statistics.median(b for _, b in pairs)


def seed_001_case():
    times, positions = np.array(SEED_001["times"], float), np.array(SEED_001["positions"], float)
    sample_times = np.linspace(times[0], times[-1], 101)

    def peer():  # the same spline, evaluated for position, velocity, acceleration at the same 101 instants
        spline = CubicSpline(times, positions, bc_type=((1, 0.0), (1, 0.0)))
        return spline(sample_times), spline(sample_times, 1), spline(sample_times, 2)

    def peer_with_jerk():  # ... and jerk, as our samples have it
        spline = CubicSpline(times, positions, bc_type=((1, 0.0), (1, 0.0)))
        return [spline(sample_times, nu) for nu in range(4)]

    def peer_same_work():  # ... plus what plan returns besides: knot states, exact peaks, all as Python lists
        spline = CubicSpline(times, positions, bc_type=((1, 0.0), (1, 0.0)))
        samples = [spline(sample_times, nu).tolist() for nu in range(4)]
        knots = [spline(times, nu).tolist() for nu in range(3)]
        peaks = []
        for nu in (1, 2, 3):  # extremes at the breaks and the roots of the next derivative (jerk: piecewise constant)
            derivative = spline.derivative(nu)
            candidates = times if nu == 3 else np.union1d(times, derivative.derivative().roots(extrapolate=False))
            values = derivative(candidates)
            best = int(np.abs(values).argmax())
            peaks.append((float(values[best]), float(candidates[best])))
        return samples, knots, peaks

    return lambda: planner.plan(SEED_001), peer, peer_with_jerk, peer_same_work


def large_spline_case(knots=10_000, joints=7, samples=1_000):
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.05, 0.5, knots))
    positions = rng.uniform(-3, 3, (knots, joints))
    body = {"method": "cubic_spline", "times": times.tolist(), "positions": positions.tolist(), "samples": samples}
    problem = planner.parse_problem(body)
    sample_times = np.linspace(times[0], times[-1], samples)

    zero = np.zeros(joints)

    def peer():
        spline = CubicSpline(times, positions, bc_type=((1, zero), (1, zero)))
        return [spline(sample_times, nu) for nu in range(4)]

    return body, problem, peer


def seed_000_case():
    t0, t1, t2, tf = SEED_000["times"]
    q0, q1, q2, qf = SEED_000["positions"]

    def peer():  # seed 000's 14x14 absolute-time matrix (eq. 9), built with numpy and solved
        def r(t, order, degree):
            return [0.0 if k < order else float(np.prod(range(k - order + 1, k + 1))) * t ** (k - order) for k in range(degree + 1)]

        A = np.zeros((14, 14))
        A[0, :5], A[1, :5], A[2, :5], A[3, :5] = r(t0, 0, 4), r(t0, 1, 4), r(t0, 2, 4), r(t1, 0, 4)
        A[4, :5], A[4, 5:9] = r(t1, 1, 4), np.negative(r(t1, 1, 3))
        A[5, :5], A[5, 5:9] = r(t1, 2, 4), np.negative(r(t1, 2, 3))
        A[6, 5:9], A[7, 5:9] = r(t1, 0, 3), r(t2, 0, 3)
        A[8, 5:9], A[8, 9:] = r(t2, 1, 3), np.negative(r(t2, 1, 4))
        A[9, 5:9], A[9, 9:] = r(t2, 2, 3), np.negative(r(t2, 2, 4))
        A[10, 9:], A[11, 9:], A[12, 9:], A[13, 9:] = r(t2, 0, 4), r(tf, 0, 4), r(tf, 1, 4), r(tf, 2, 4)
        b = np.array([q0, 0, 0, q1, 0, 0, q1, q2, 0, 0, q2, qf, 0, 0], float)
        return np.linalg.solve(A, b)

    return lambda: planner.plan(SEED_000), peer


def quintic_case():
    import ruckig

    rng = np.random.default_rng(1)
    start, goal = rng.uniform(-2, 2, 7), rng.uniform(-2, 2, 7)
    velocity, acceleration, jerk = [2.0] * 7, [5.0] * 7, [50.0] * 7
    body = {
        "method": "quintic",
        "times": [0, 3],
        "start": {"position": start.tolist()},
        "goal": {"position": goal.tolist()},
        "limits": {"velocity": velocity, "acceleration": acceleration, "jerk": jerk},
    }
    otg = ruckig.Ruckig(7)
    inp = ruckig.InputParameter(7)
    inp.current_position, inp.target_position = start.tolist(), goal.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = velocity, acceleration, jerk
    trajectory = ruckig.Trajectory(7)
    return lambda: planner.plan(body), lambda: otg.calculate(inp, trajectory)


def seed_sized_cases():
    """The barred seed-sized cases, the same in every tree: [(name, ours, peer, bar)]."""
    ours, _, _, peer_same_work = seed_001_case()
    cases = [("seed 001 spline plan / scipy same work", ours, peer_same_work, 0.6)]
    cases.append(("seed 000 4-3-4 plan / numpy 14x14 solve", *seed_000_case(), 5.0))
    cases.append(("7-joint quintic plan / ruckig calculate", *quintic_case(), 150.0))
    return cases


def worker():
    """The --worker loop: for each case index read on stdin, one (ours_s, peer_s) pair timed here, as a JSON line."""
    planner.warm_up()
    cases = seed_sized_cases()
    print("ready", flush=True)
    for line in sys.stdin:
        _, ours, peer, _ = cases[int(line)]
        print(json.dumps([per_call(ours), per_call(peer)]), flush=True)


def against(commit: str, rounds: int = 3) -> None:
    """This tree's seed-sized cases against the same at `commit` (module docstring): best of `rounds` interleaved rounds."""
    tree = Path(f"/tmp/old_{commit}")
    if not (tree / "planner").is_dir():
        tree.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    process = subprocess.Popen(
        [sys.executable, str(Path(__file__).resolve()), WORKER, str(tree)], cwd=tree, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout.readline().strip() == "ready"
        planner.warm_up()
        cases = seed_sized_cases()
        best = [[float("inf")] * 4 for _ in cases]  # ours, peer, ratio, ratio at commit
        for _ in range(rounds):
            for index, (_, ours, peer, _) in enumerate(cases):
                ours_s, peer_s = per_call(ours), per_call(peer)
                process.stdin.write(f"{index}\n")
                process.stdin.flush()
                old_ours, old_peer = json.loads(process.stdout.readline())
                if ours_s / peer_s < best[index][2]:
                    best[index][:3] = ours_s, peer_s, ours_s / peer_s
                best[index][3] = min(best[index][3], old_ours / old_peer)
    finally:
        process.stdin.close()
        process.wait()
    print(f"{'case':<44} {'ours':>10} {'peer':>10} {'ratio':>7} {'at ' + commit:>12} {'bar':>6}")
    for (name, _, _, bar), (ours_s, peer_s, r, old) in zip(cases, best):
        print(f"{name:<44} {ours_s * 1e3:8.3f}ms {peer_s * 1e3:8.3f}ms {r:7.2f} {old:12.2f} {bar:6.1f} {'ok' if r <= bar else 'OVER BAR'}")


def main():
    arguments = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    arguments.add_argument("--against", metavar="COMMIT", help="also time the seed-sized cases at COMMIT, interleaved (best of 3)")
    arguments.add_argument(WORKER, metavar="TREE", help=argparse.SUPPRESS)
    options = arguments.parse_args()
    if options.worker:
        return worker()
    if options.against:
        return against(options.against)
    planner.warm_up()
    rows = []
    ours, peer, peer_with_jerk, peer_same_work = seed_001_case()
    rows.append(("seed 001 spline plan (limits, 101 samples) / scipy doing the same work (bench/README.md)", *ratio(ours, peer_same_work), 0.6, 0.3))
    rows.append(("  same / scipy CubicSpline + 4 derivatives at 101 t only (no peaks, knots or lists)", *ratio(ours, peer_with_jerk), None, None))
    rows.append(("  same / scipy CubicSpline + 3 derivatives at 101 t only", *ratio(ours, peer), None, None))
    body, problem, peer = large_spline_case()
    rows.append(
        (
            "10k knots x 7 joints, 1000 samples, as served (solve_problem) / CubicSpline + 4 derivatives",
            *ratio(lambda: planner.solve_problem(problem), peer, 3, 1.0),
            10.0,
            3.0,
        )
    )
    rows.append(
        ("  same through plan() (validation, and the response as Python lists)", *ratio(lambda: planner.plan(body), peer, 3, 1.0), None, None)
    )
    ours, peer = seed_000_case()
    rows.append(("seed 000 4-3-4 plan / numpy build + solve of the dense 14x14", *ratio(ours, peer), 5.0, 3.0))
    ours, peer = quintic_case()
    rows.append(("7-joint quintic with limits plan / ruckig calculate (same start, goal, limits)", *ratio(ours, peer), 150.0, 50.0))

    print(f"{'measure':<92} {'ratio':>7} {'ours':>10} {'peer':>10} {'bar':>6} {'aim':>6}")
    for name, r, a, b, bar, aim in rows:
        if bar is None:  # shown for reference
            print(f"{name:<92} {r:7.2f} {a * 1e3:8.3f}ms {b * 1e3:8.3f}ms {'-':>6} {'-':>6}")
            continue
        verdict = "ok" if r <= bar else "OVER BAR"
        print(f"{name:<92} {r:7.2f} {a * 1e3:8.3f}ms {b * 1e3:8.3f}ms {bar:6.1f} {aim:6.1f} {verdict}")

    tracemalloc.start()
    planner.plan(body)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"peak traced memory of plan() for 10k knots x 7 joints, 1000 samples: {peak / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
