"""Pointwise inverse kinematics along a Cartesian line: ours (Pinocchio + damped least squares) against the Robotics
Toolbox for Python (``ctraj`` + ``ikine_LM``), in the same run, on the same 1,000 poses.

    .venv/bin/python bench/bench_ik.py            (needs the ``bench`` extra: roboticstoolbox-python)

Franka Panda (the catalogue's modified DH table, to the flange), from q0 = (0, -0.3, 0, -2.2, 0, 2.0, pi/4), a 0.4 m
straight line along the base y axis with the start orientation held, 1,000 poses from ``ctraj`` (the toolbox's own
Cartesian interpolation, timed on its side). Each side solves every pose warm-started from the previous solution:
ours with ``planner.robots.inverse_kinematics_along`` (to |e| <= 1e-10), the toolbox with ``ikine_LM(q0=previous)`` on
its ETS form of the robot: with its defaults (the bar's peer), with a tolerance as tight as ours, and with that
tolerance and ``slimit=1`` (no random restarts prepared per call: its fastest warm-started setting). The two are timed interleaved, median of the repeats. Task
errors are measured for both by the same forward kinematics (ours; the toolbox's own FK agrees to 1e-15 m).

Bar: ours <= 0.1x the toolbox's time; aim: <= 0.02x.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.robots import catalogue_robot, inverse_kinematics_along  # noqa: E402

SAMPLES = 1000
LENGTH = 0.4  # m, along the base y axis
Q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4])
REPEATS = 3
BAR, AIM = 0.1, 0.02
TIGHT_TOLERANCE = 0.5e-20
"""ikine_LM stops when E = e^T e / 2 < tol: 0.5e-20 is |e| < 1e-10, our tolerance."""


def toolbox_panda(robot):
    """The toolbox's Panda built from our catalogue's table: RevoluteMDH rows, the flange as the tool, our limits."""
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = [
        rtb.RevoluteMDH(a=row.a, alpha=row.alpha, d=float(row.d or 0.0), offset=row.offset, qlim=robot.position_limits[j].tolist())
        for j, row in enumerate(robot.dh.dh.joints)
    ]
    return rtb.DHRobot(links, name="panda", tool=SE3(np.array(robot.dh.tool.position).tolist()) if robot.dh.tool else SE3())


def rotation_angle(rotation: np.ndarray) -> float:
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]]) / 2
    return math.atan2(float(np.linalg.norm(axis)), (np.trace(rotation) - 1) / 2)


def worst_errors(robot, configurations, targets) -> tuple[float, float]:
    position, orientation = 0.0, 0.0
    for q, target in zip(configurations, targets):
        pose = robot.forward(q)
        position = max(position, float(np.linalg.norm(pose[:3, 3] - target[:3, 3])))
        orientation = max(orientation, rotation_angle(pose[:3, :3].T @ target[:3, :3]))
    return position, orientation


def main() -> int:
    try:
        from roboticstoolbox.tools.trajectory import ctraj
        from spatialmath import SE3
    except ImportError:
        print("bench_ik: needs roboticstoolbox-python (pip install -e '.[bench]')")
        return 2
    robot = catalogue_robot("panda")
    peer = toolbox_panda(robot)
    start = robot.forward(Q0)
    goal = start.copy()
    goal[1, 3] += LENGTH
    fk_gap = max(float(np.abs(np.array(peer.fkine(q).A) - robot.forward(q)).max()) for q in np.random.default_rng(0).uniform(-1, 1, (20, 7)))
    print(f"Panda, {SAMPLES} poses, {LENGTH} m line along y, fixed orientation; |FK ours - FK toolbox| = {fk_gap:.1e} m")
    poses = ctraj(SE3(start, check=False), SE3(goal, check=False), SAMPLES)
    targets = np.array([pose.A for pose in poses])  # the same poses for both sides

    def ours():
        return inverse_kinematics_along(robot, targets, "pose", Q0)

    ets = peer.ets()  # the toolbox's fastest form of the same robot (its C++ kinematics, no DH conversion per call)

    def toolbox(**options):
        trajectory = ctraj(SE3(start, check=False), SE3(goal, check=False), SAMPLES)
        q, solutions, iterations, failures = Q0, [], [], 0
        for pose in trajectory:
            solution = ets.ikine_LM(pose, q0=q, **options)
            failures += not solution.success
            q = solution.q
            solutions.append(q)
            iterations.append(solution.iterations)
        return np.array(solutions), np.array(iterations), failures

    peers = {
        "default": ("toolbox ikine_LM, defaults", {}),
        "tight": ("toolbox ikine_LM, tol as ours", {"tol": TIGHT_TOLERANCE}),
        "tuned": ("toolbox, tol as ours, slimit=1", {"tol": TIGHT_TOLERANCE, "slimit": 1}),
    }
    ours()  # warm (imports, caches)
    toolbox()
    timings = {key: [] for key in ("ours", *peers)}
    results = {}
    for _ in range(REPEATS):
        for key in timings:
            begin = time.perf_counter()
            results[key] = ours() if key == "ours" else toolbox(**peers[key][1])
            timings[key].append(time.perf_counter() - begin)
    median = {key: statistics.median(values) for key, values in timings.items()}

    path = results["ours"]
    ours_errors = (float(path.task_errors[:, 0].max()), float(path.task_errors[:, 1].max()))
    ours_fk_errors = worst_errors(robot, path.q, targets)
    print(f"{'':<34} {'time [s]':>9} {'ratio':>7} {'iterations/sample (mean, max)':>30} {'worst error [m, rad] by FK':>28}")
    print(
        f"{'ours (Pinocchio, DLS, warm start)':<34} {median['ours']:>9.4f} {'':>7} {path.iterations.mean():>20.2f}, {path.iterations.max():>3d}"
        f"      {ours_fk_errors[0]:.1e}, {ours_fk_errors[1]:.1e}"
    )
    for key, (label, _) in peers.items():
        q, iterations, failures = results[key]
        errors = worst_errors(robot, q, targets)
        print(
            f"{label:<34} {median[key]:>9.4f} {median['ours'] / median[key]:>6.3f}x {iterations.mean():>20.2f}, {iterations.max():>3d}"
            f"      {errors[0]:.1e}, {errors[1]:.1e}" + (f"  ({failures} poses not converged)" if failures else "")
        )
    assert max(ours_errors) <= 1e-9 and max(ours_fk_errors) <= 1e-9, "our task error above 1e-9"
    ratio = median["ours"] / median["default"]
    verdict = "aim met" if ratio <= AIM else ("bar met" if ratio <= BAR else "BAR MISSED")
    print(
        f"ours / toolbox (defaults, as the issue measured it): {ratio:.3f}x  (bar <= {BAR}x, aim <= {AIM}x): {verdict}; branch switches: {len(path.branch_switches)}"
    )
    return 0 if ratio <= BAR else 1


if __name__ == "__main__":
    sys.exit(main())
