"""Ruckig per segment in each segment's own unit of time: the 7-joint 20-knot jerk-limited via-point problem."""

import numpy as np
import pytest

from planner.errors import SolverFailure
from planner.min_time import min_time, ruckig_method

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


# segment 2 of the 7 x 20 problem in the motion's own normalized units (time unit 64 s): ruckig 0.19.4 fails there
# ("error in step 2 in dof: 5"), and finds it in the segment's unit of time
FAILING_START = (
    np.array([0.45815, 0.2397, 0.0374625, 0.2007, 0.0358, 0.04965, -0.1594625]),
    np.array(
        [-1.614276888448021, -9.299353386189091, -1.454252292440527, -2.265238203332572, 5.481225210710569, 10.09826822948707, 6.768422371276401]
    ),
    np.array(
        [51.10168164441537, -1211.034075131138, 227.9368961631691, -1574.695319820089, 250.4508607020593, -680.2952174699086, 157.1846216702265]
    ),
)
FAILING_TARGET = (
    np.array([0.38845, -0.261, 0.084525, -0.3991, 0.25795, -0.0777, 0.0367]),
    np.array(
        [-4.711001170991713, -5.095636076987321, 2.430421813809189, -20.02252145718181, 4.833097416958749, -17.52261014656978, 2.076815121690894]
    ),
    np.array(
        [-267.4174233180443, 1452.068435505088, -91.34429891125963, 800.9967384960697, -297.9529083713807, -621.4380809807335, -376.9399388192572]
    ),
)
FAILING_LIMITS = (
    np.array([34.8, 69.6, 17.4, 69.6, 41.76, 83.52, 20.88]),
    np.array([15360.0, 15360, 5120, 25600, 15360, 40960, 10240]),
    np.array([491520000.0, 491520000, 163840000, 819200000, 491520000, 1310720000, 327680000]),
)


def _single_joint_minimum(j: int) -> float:
    import ruckig

    start = tuple(x[j : j + 1] for x in FAILING_START)
    target = tuple(x[j : j + 1] for x in FAILING_TARGET)
    limits = tuple(x[j : j + 1] for x in FAILING_LIMITS)
    scale = 2.0**6  # each joint alone in a unit of time 1 / 64 of the motion's, like the segment's
    _, duration = ruckig_method._calculate(
        ruckig,
        (start[0], start[1] / scale, start[2] / scale**2),
        (target[0], target[1] / scale, target[2] / scale**2),
        limits[0] / scale,
        limits[1] / scale**2,
        limits[2] / scale**3,
        1,
    )
    return duration / scale


def test_the_global_unit_fails_and_the_segment_unit_finds_the_synchronized_minimum():
    import ruckig

    with pytest.raises(ruckig.RuckigError, match="step 2"):
        ruckig_method._calculate(ruckig, FAILING_START, FAILING_TARGET, *FAILING_LIMITS, 7)
    rows, duration = ruckig_method._segment_profile(ruckig, 2, FAILING_START, FAILING_TARGET, FAILING_LIMITS, 7, 0.02)
    # the time-synchronized duration is the slowest joint's own minimum (joint 1 here), each found by ruckig alone
    assert duration == pytest.approx(max(_single_joint_minimum(j) for j in range(7)), rel=1e-9)
    assert duration == pytest.approx(0.01086399185503817, rel=1e-9)
    assert len(rows) == 7 and all(r[0, 0] == 0.0 for r in rows)
    for r, p, v, a in zip(rows, *FAILING_START):
        assert (r[0, 1], r[0, 2], r[0, 3]) == pytest.approx((p, v, a), rel=1e-9, abs=1e-9)


def test_seven_by_twenty_jerk_waypoints_ruckig_per_segment_is_verified():
    body = panda_waypoints(20, 20)
    entry = min_time({**body, "methods": ["uniform_scaling", "ruckig"]})["methods"]["ruckig"]
    assert entry["status"] == "ok" and entry["mode"] == "per_segment", entry.get("message")
    assert len(entry["segment_durations"]) == 19
    assert entry["duration"] == pytest.approx(sum(entry["segment_durations"]), rel=1e-12)
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["duration"] == pytest.approx(19.091029147, rel=1e-6)  # ruckig 0.19.4


def test_a_segment_ruckig_never_solves_is_named(monkeypatch):
    def failing(*arguments):
        raise RuntimeError("[ruckig] error in step 2 in dof: 5 for t sync: 0.010864\ninput: ...")

    import ruckig

    monkeypatch.setattr(ruckig_method, "_calculate", failing)
    with pytest.raises(SolverFailure, match=r"segment 2 \(knot 2 to 3\).*error in step 2 in dof: 5.*ruckig's own calculation failing"):
        ruckig_method._segment_profile(ruckig, 2, FAILING_START, FAILING_TARGET, FAILING_LIMITS, 7, 0.02)
    entry = min_time({**panda_waypoints(10, 10), "methods": ["uniform_scaling", "ruckig"]})["methods"]["ruckig"]
    assert entry["status"] == "failed" and entry["message"].startswith("ruckig finds no profile for segment 0 (knot 0 to 1)")


def test_an_unreachable_target_state_is_said():
    velocity, jerk = np.array([1.0, 1.0]), np.array([10.0, 10.0])
    # joint 1 arrives at 0.9 with acceleration -2: just before it moved at 0.9 + 4 / 20 = 1.1 > 1
    why = ruckig_method._jerk_unreachable((np.zeros(2), np.array([0.5, 0.9]), np.array([0.0, -2.0])), velocity, jerk)
    assert why is not None and why.startswith("joint 1 arrives with velocity 0.9") and "1.1" in why
    assert ruckig_method._jerk_unreachable((np.zeros(2), np.array([0.5, 0.9]), np.array([0.0, 1.0])), velocity, jerk) is None


def test_the_default_mode_reads_the_family_one_move_flag(monkeypatch):
    """state_to_state exactly where the family registry says the problem is one move between two states."""
    import dataclasses

    from planner.families import FAMILIES
    from planner.min_time import parse_min_time

    limits = {"velocity": 2.0, "acceleration": 4.0, "jerk": 40.0}
    two = parse_min_time({"method": "trapezoidal", "positions": [[0.0], [1.0]], "limits": limits})
    three = parse_min_time({"method": "trapezoidal", "positions": [[0.0], [1.0], [0.5]], "limits": limits})
    spline = parse_min_time({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "limits": limits})
    assert [ruckig_method.mode(r) for r in (two, three, spline)] == ["state_to_state", "per_segment", "per_segment"]
    monkeypatch.setitem(FAMILIES, "cubic_spline", dataclasses.replace(FAMILIES["cubic_spline"], one_move=lambda problem: len(problem.times) == 2))
    assert ruckig_method.mode(spline) == "state_to_state"
