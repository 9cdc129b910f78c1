"""Honest minimum times (issue 12): scale invariance, exact verification of the peers, certification,
limits a method cannot honour, `fastest` among verified answers only, and the request's time budget."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from planner import solve
from planner.min_time import min_time, parse_min_time, ruckig_method, toppra_method
from planner.min_time.normalization import Normalization
from tests.seeds import SEED_000_LIMITED, SEED_001, SEED_003, SEED_004_LIMITED


def tiny_body(s: float) -> dict:
    """The issue's repro: positions [0, s, 0] at times [0, 1, 2], every limit s."""
    return {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, s, 0], "limits": {"velocity": s, "acceleration": s, "jerk": s}}


def answer(entry: dict) -> float | None:
    """A method's duration: the verified one, or the informational one of a not_applicable TOPP-RA."""
    return entry.get("duration", entry.get("duration_ignoring_jerk"))


@pytest.fixture(scope="module")
def unit_scale():
    return min_time(tiny_body(1.0))


def test_unit_scale_reference(unit_scale):
    m = unit_scale["methods"]
    assert m["uniform_scaling"]["duration"] == pytest.approx(math.sqrt(24), rel=1e-12)  # jerk binds: k^3 = 6 * 4 (exact peaks)
    assert m["ruckig"]["status"] == "ok" and m["ruckig"]["duration"] == pytest.approx(8 / math.sqrt(3), rel=1e-9)
    assert m["toppra"]["status"] == "not_applicable" and "jerk" in m["toppra"]["message"]
    assert m["toppra"]["duration_ignoring_jerk"] == pytest.approx(4.0197, abs=1e-4) and "duration" not in m["toppra"]
    assert unit_scale["fastest"] == "ruckig" and unit_scale["fastest_same_path"] == "uniform_scaling"


# 2^-1030 is subnormal but exact: the normalization's powers of two carry it without rounding
@pytest.mark.parametrize("s", [1e-300, 1e-30, 1e-6, 1e6, 1e9, 2.0**-1030], ids=["1e-300", "1e-30", "1e-6", "1e6", "1e9", "2^-1030"])
def test_durations_are_invariant_when_positions_and_limits_scale_together(unit_scale, s):
    result = min_time(tiny_body(s))
    for name, reference in unit_scale["methods"].items():
        entry = result["methods"][name]
        assert entry["status"] == reference["status"], (name, entry.get("message"))
        assert answer(entry) == pytest.approx(answer(reference), rel=1e-9), name
        if entry["status"] == "ok":
            assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert result["fastest"] == "ruckig"  # before: TOPP-RA "ok" with 2.0 s at 2.44e6 x the limits (s <= 1e-30)


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_durations_are_invariant_under_per_joint_scaling_of_random_problems(seed):
    rng = np.random.default_rng(seed)
    dof, knots = int(rng.integers(1, 4)), int(rng.integers(3, 6))
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, knots - 1)])).tolist()
    positions = rng.uniform(-1, 1, (knots, dof))
    limits = {"velocity": rng.uniform(0.5, 2, dof), "acceleration": rng.uniform(1, 5, dof)}
    if seed % 2:
        limits["jerk"] = rng.uniform(5, 50, dof)
    family = "cubic_spline" if seed % 2 else "via_points"
    base = min_time({"method": family, "times": times, "positions": positions.tolist(), "limits": {q: v.tolist() for q, v in limits.items()}})
    scale = 10.0 ** rng.integers(-250, 7, dof).astype(float)  # a different unit per joint
    scaled = min_time(
        {"method": family, "times": times, "positions": (positions * scale).tolist(), "limits": {q: (v * scale).tolist() for q, v in limits.items()}}
    )
    for name, reference in base["methods"].items():
        entry = scaled["methods"][name]
        assert entry["status"] == reference["status"] and answer(reference) is not None, (name, entry.get("message"))
        assert answer(entry) == pytest.approx(answer(reference), rel=1e-9), name


def test_subnormal_limits_are_refused_by_every_method():
    # before: Ruckig "ok" with duration 0.0, picked fastest; the JSON 5e-324 arrives as 4.94e-324 (one bit)
    result = min_time(
        {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1e-310, 0], "limits": {"velocity": 5e-324, "acceleration": 5e-324}}
    )
    for entry in result["methods"].values():
        assert entry["status"] == "failed" and "duration" not in entry
        assert "subnormal" in entry["message"] and "limits.velocity[0]" in entry["message"]
    assert result["fastest"] is None and result["fastest_same_path"] is None and result["baseline"] is None


def test_a_subnormal_motion_is_refused_by_every_method():
    result = min_time(tiny_body(1e-315))
    assert {e["status"] for e in result["methods"].values()} == {"failed"}
    assert all("limits.velocity[0]" in e["message"] for e in result["methods"].values())
    result = min_time({**tiny_body(1e-315), "limits": {"velocity": 1.0, "acceleration": 1.0}})
    assert all("joint 0 moves only" in e["message"] for e in result["methods"].values())


def _retiming(body: dict, gridpoints: int = 1000):
    request = parse_min_time({**body, "toppra": {"gridpoints": gridpoints}})
    trajectory = solve(request, time_scaling="none").trajectory
    normalization = Normalization.of(trajectory, request.limit_arrays)
    return normalization, toppra_method.retime(trajectory, normalization, request.toppra.gridpoints)


@pytest.mark.parametrize("body", [SEED_000_LIMITED, SEED_001, SEED_003, SEED_004_LIMITED], ids=["seed000", "seed001", "seed003", "seed004"])
def test_toppra_exact_motion_is_toppras_own_output(body):
    normalization, retiming = _retiming(body)
    exact, output = retiming.motion, retiming.toppra_output
    assert exact.duration == pytest.approx(output.duration, rel=1e-12)
    times = np.linspace(0.0, exact.duration, 40_001)
    for order in (0, 1, 2):
        theirs = np.asarray(output(times, order)).reshape(times.size, -1)
        scale = np.abs(theirs).max(axis=0)
        assert np.abs(exact(times, order) - theirs).max(axis=0) == pytest.approx(0.0, abs=1e-9 * scale.max()), order
    # the exact peaks bound dense sampling from above and agree with it closely
    for quantity, order in (("velocity", 1), ("acceleration", 2)):
        sampled = np.abs(exact(times, order)).max(axis=0)
        peak = np.abs(exact.peak(order)[0])
        assert np.all(peak >= sampled * (1 - 1e-12)) and np.all(peak <= sampled * (1 + 1e-3) + 1e-12), quantity


def test_seed_003_toppra_is_certified_by_time_scaling():
    normalization, retiming = _retiming(SEED_003)
    output = retiming.toppra_output
    times = np.linspace(0.0, output.duration, 100_001)
    sampled = float(np.max(np.abs(np.asarray(output(times, 2)).reshape(times.size, -1)) / normalization.limits["acceleration"]))
    assert sampled > 1.01  # toppra's own output is over the acceleration limit; it used to be reported "ok"
    entry = min_time({**SEED_003, "include_samples": True, "samples": 10_000})["methods"]["toppra"]
    assert entry["status"] == "ok" and entry["raw_max_limit_ratio"] >= sampled
    assert entry["duration"] == pytest.approx(entry["raw_duration"] * math.sqrt(entry["raw_max_limit_ratio"]), rel=1e-12)
    acceleration = np.abs(np.asarray(entry["samples"]["acceleration"])) / np.array(SEED_003["limits"]["acceleration"])
    velocity = np.abs(np.asarray(entry["samples"]["velocity"])) / np.array(SEED_003["limits"]["velocity"])
    assert acceleration.max() <= 1 + 1e-9 and velocity.max() <= 1 + 1e-9
    assert acceleration.max() > 0.999  # the scaling is the least that certifies: the limit is reached


def test_toppra_with_a_jerk_limit_is_not_applicable_and_never_fastest():
    plain = min_time(SEED_001)["methods"]["toppra"]
    result = min_time({**SEED_001, "limits": {**SEED_001["limits"], "jerk": 2e5}})
    entry = result["methods"]["toppra"]
    assert entry["status"] == "not_applicable" and "duration" not in entry and "jerk" in entry["message"]
    assert entry["duration_ignoring_jerk"] == pytest.approx(plain["duration"], rel=1e-12)
    assert result["fastest"] != "toppra" and result["fastest_same_path"] == "uniform_scaling"


def test_fastest_is_among_verified_answers_and_the_along_path_answer_is_separate():
    result = min_time(SEED_001)
    m = result["methods"]
    assert [m[n]["same_path"] for n in m] == [True, True, False, False]
    assert all(e["through_knots"] for e in m.values())  # ruckig per segment reaches every knot
    assert result["fastest"] == "ruckig" and result["fastest_same_path"] == "toppra"
    ok = {n: e["duration"] for n, e in m.items() if e["status"] == "ok"}
    assert m[result["fastest"]]["duration"] == min(ok.values())
    # seed 000: toppra's own 3.6927 s is 1.96 % over the acceleration limit; certified 3.7287 s, slower than Ruckig
    seed_000 = min_time(SEED_000_LIMITED)
    assert seed_000["methods"]["toppra"]["raw_duration"] == pytest.approx(3.6927, abs=1e-4)
    assert seed_000["methods"]["toppra"]["duration"] == pytest.approx(3.7287, abs=1e-4)
    assert seed_000["fastest"] == "ruckig" and seed_000["fastest_same_path"] == "toppra"
    via = min_time({**SEED_004_LIMITED, "ruckig": {"mode": "state_to_state"}})["methods"]["ruckig"]
    assert via["through_knots"] is False and via["same_path"] is False


def _ruckig_inputs(rng, dof: int, jerk: bool):
    start = (rng.uniform(-1, 1, dof), rng.uniform(-1.5, 1.5, dof), rng.uniform(-1, 1, dof))  # |v| may exceed 1: brake phases
    target = (rng.uniform(-1, 1, dof), rng.uniform(-0.5, 0.5, dof), rng.uniform(-0.5, 0.5, dof) if jerk else np.zeros(dof))
    limits = (np.ones(dof), rng.uniform(1, 3, dof), rng.uniform(2, 10, dof) if jerk else np.full(dof, np.inf))
    return start, target, limits


@pytest.mark.parametrize("seed", range(6))
def test_ruckig_exact_profile_is_what_at_time_evaluates(seed):
    import ruckig

    rng = np.random.default_rng(seed)
    dof, jerk = 1 + seed % 3, seed % 2 == 0
    segments, durations, trajectories = [], [], []
    start, target, limits = _ruckig_inputs(rng, dof, jerk)
    for _ in range(2):  # two segments chained, the second from where the first ends
        trajectory, duration = ruckig_method._calculate(ruckig, start, target, *limits, dof)
        segments.append(ruckig_method._phases(trajectory, duration))
        durations.append(duration)
        trajectories.append(trajectory)
        start = tuple(np.asarray(x) for x in trajectory.at_time(duration))
        target = (rng.uniform(-1, 1, dof), np.zeros(dof), np.zeros(dof))
    motion, ends = ruckig_method._piecewise_cubic(segments, durations)
    assert motion.duration == pytest.approx(sum(durations), rel=1e-15)
    starts = np.concatenate([[0.0], ends[:-1]])
    for trajectory, begin, duration in zip(trajectories, starts, durations):
        local = np.linspace(0.0, duration, 2001)[1:-1]
        theirs = np.array([trajectory.at_time(t) for t in local])  # (T, 3, dof)
        for order in range(3):
            assert np.abs(motion(begin + local, order) - theirs[:, order]).max() < 1e-9, order


def test_ruckig_reach_check_finds_a_missed_target():
    import ruckig

    rng = np.random.default_rng(11)
    start, target, limits = _ruckig_inputs(rng, 2, True)
    trajectory, duration = ruckig_method._calculate(ruckig, start, target, *limits, 2)
    motion, ends = ruckig_method._piecewise_cubic([ruckig_method._phases(trajectory, duration)], [duration])
    states = np.stack([np.stack([start[r], target[r]]) for r in range(3)])  # (3, 2 states, dof)
    assert ruckig_method._reach_error(motion, ends, states, jerk_limited=True) is None
    missed = states.copy()
    missed[0, 1, 1] += 1e-4
    assert "segment 0 end, joint 1: position" in ruckig_method._reach_error(motion, ends, missed, jerk_limited=True)
    missed = states.copy()
    missed[1, 0, 0] += 1e-3
    assert "segment 0 start, joint 0: velocity" in ruckig_method._reach_error(motion, ends, missed, jerk_limited=True)


def thousand_knots() -> dict:
    rng = np.random.default_rng(1)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, 999)])).round(4).tolist()
    positions = np.cumsum(rng.uniform(-1, 1, (1000, 2)), axis=0).round(4).tolist()
    return {
        "method": "cubic_spline",
        "times": times,
        "positions": positions,
        "limits": {"velocity": [2, 3], "acceleration": [5, 6]},
        "optimized_durations": {"max_wall_time_s": 15},
    }


def test_the_anytime_method_returns_its_best_answer_within_the_time_budget():
    body = {**thousand_knots(), "methods": ["optimized_durations", "uniform_scaling"]}
    started = time.perf_counter()
    result = min_time(body, time_budget_s=2.0)
    assert time.perf_counter() - started < 2.5  # max_wall_time_s is 15: the budget caps it
    m = result["methods"]
    entry = m["optimized_durations"]
    assert entry["status"] == "ok" and entry["duration"] <= m["uniform_scaling"]["duration"] * (1 + 1e-12)
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert any("wall-time cap" in note and "time budget" in note and "anytime" in note for note in entry["notes"])
    assert list(m) == ["optimized_durations", "uniform_scaling"]  # answered in the requested order


def test_every_method_returns_within_the_time_budget():
    body = thousand_knots()
    min_time({**body, "methods": ["toppra", "ruckig"], "toppra": {"gridpoints": 10}})  # imports and first calls
    started = time.perf_counter()
    result = min_time(body, time_budget_s=2.0)
    assert time.perf_counter() - started < 2.5
    m = result["methods"]
    for name, entry in m.items():  # each one answered, or says the budget was spent before it started
        assert entry["status"] == "ok" or entry["message"] == "no time left in the request budget", name
    assert m["uniform_scaling"]["status"] == "ok"
    if m["optimized_durations"]["status"] == "ok":  # it runs last, with what the others left
        assert m["optimized_durations"]["duration"] <= m["uniform_scaling"]["duration"] * (1 + 1e-12)


def test_nothing_left_of_the_budget():
    result = min_time(SEED_001, time_budget_s=0.0)
    m = result["methods"]
    assert m["uniform_scaling"]["status"] == "ok"
    for name in ("toppra", "ruckig", "optimized_durations"):
        assert m[name] == {
            "status": "failed",
            "message": "no time left in the request budget",
            "solve_time_s": 0.0,
            "same_path": m[name]["same_path"],
            "through_knots": True,
        }
    assert result["fastest"] == "uniform_scaling"


def test_a_stationary_plan_has_no_minimum_time_in_any_method():
    # before: TOPP-RA "ok" with 0.00057 s (any path speed is feasible when nothing moves), picked fastest
    result = min_time(
        {"method": "cubic_spline", "times": [0, 1, 2], "positions": [[1, 2], [1, 2], [1, 2]], "limits": {"velocity": 1, "acceleration": 1}}
    )
    assert {e["status"] for e in result["methods"].values()} == {"not_applicable"}
    assert all("stationary" in e["message"] for e in result["methods"].values())
    assert result["fastest"] is None and result["fastest_same_path"] is None


def test_a_joint_that_returns_to_its_start_is_scaled_by_its_excursion():
    # the goal position is the start's up to rounding (1.8e-15): the unit must come from the 0.1975 excursion,
    # not from the knots' spread (that unit made Ruckig miss its target by 1e-3)
    body = {
        "method": "quintic",
        "times": [0, 2],
        "start": {"position": 0, "velocity": 0.5},
        "goal": {"position": 0},
        "limits": {"velocity": 1, "acceleration": 2},
    }
    m = min_time(body)["methods"]
    assert all(e["status"] == "ok" and e["max_limit_ratio"] <= 1 + 1e-9 for e in m.values())
    scaled = min_time({**body, "start": {"position": 0, "velocity": 0.5e-200}, "limits": {"velocity": 1e-200, "acceleration": 2e-200}})["methods"]
    for name, entry in m.items():
        assert scaled[name]["duration"] == pytest.approx(entry["duration"], rel=1e-9), name


@pytest.mark.parametrize("fraction", [1 - 1e-7, 1 - 1e-10, 1.0, 1 + 1e-9])
def test_ruckig_targets_on_a_limit_are_kept_inside_it(fraction):
    """Seed 001's acceleration peaks at knot 2 (-972.857). With the acceleration limit at that peak (times a hair),
    per-segment Ruckig targets the uniformly scaled plan's knot states, whose binding knot sits exactly on the
    limit (up to an ulp): the targets must be clipped just inside, or Ruckig refuses them ("target acceleration
    undercuts its minimum acceleration limit"). A clip loosened to 1 + 1e-6 fails here."""
    body = {**SEED_001, "limits": {"velocity": 1e4, "acceleration": 972.857142857 * fraction, "jerk": 1e5}, "methods": ["ruckig"]}
    entry = min_time(body)["methods"]["ruckig"]
    assert entry["status"] == "ok", entry.get("message")
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["duration"] == pytest.approx(sum(entry["segment_durations"]), rel=1e-12)
