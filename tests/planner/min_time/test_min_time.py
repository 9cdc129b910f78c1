"""planner.min_time against the figures measured here (issue 4, DESIGN §2 "Minimum time, compared")."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.min_time import min_time
from tests.seeds import SEED_000_LIMITED, SEED_001, SEED_003, SEED_004_LIMITED

# acceleration binds at the shared knots t1, t2 (a tie the fixed point alone cannot break)
OPTIMUM_001 = 2.2304  # exact along-path optimum (three bang-bang moves)
OPTIMUM_003 = 2.0139  # straight joint-line optimum


def methods(body, **extra):
    return min_time({**body, **extra})["methods"]


@pytest.fixture(scope="module")
def seed_001():
    return min_time(SEED_001)


@pytest.fixture(scope="module")
def seed_003():
    return min_time(SEED_003)


def test_seed_001_uniform_and_baseline(seed_001):
    entry = seed_001["methods"]["uniform_scaling"]
    assert entry["status"] == "ok"
    assert entry["duration"] == pytest.approx(3.6973, abs=1e-4)
    assert entry["factor"] == pytest.approx(1.2324, abs=1e-4)
    assert seed_001["baseline"]["duration"] == entry["duration"]
    assert entry["max_limit_ratio"] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("gridpoints, expected", [(100, 2.3120), (500, 2.2482), (1000, 2.2394)])
def test_seed_001_toppra_figures(gridpoints, expected):
    entry = methods(SEED_001, methods=["toppra"], toppra={"gridpoints": gridpoints})["toppra"]
    assert entry["status"] == "ok" and entry["gridpoints"] == gridpoints
    assert entry["raw_duration"] == pytest.approx(expected, abs=5e-4)  # toppra's own duration (issue 4 figures)
    # certified: toppra's profile is over the velocity limit between grid points (exact check), scaled back within
    assert 1 < entry["raw_max_limit_ratio"] < 1.01 and entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["raw_duration"] < entry["duration"] <= entry["raw_duration"] * entry["raw_max_limit_ratio"]
    assert entry["duration"] >= OPTIMUM_001 - 1e-4  # a feasible motion along the path cannot beat its optimum


def test_toppra_converges_toward_the_optimum_from_above():
    entries = [methods(SEED_001, methods=["toppra"], toppra={"gridpoints": n})["toppra"] for n in (50, 200, 800, 3000)]
    for key in ("raw_duration", "duration"):
        durations = [e[key] for e in entries]
        assert all(d >= OPTIMUM_001 - 1e-4 for d in durations)
        assert all(a > b for a, b in zip(durations, durations[1:]))
        assert durations[-1] - OPTIMUM_001 < 0.005


def test_seed_001_ruckig_per_segment(seed_001):
    entry = seed_001["methods"]["ruckig"]
    assert entry["status"] == "ok" and entry["mode"] == "per_segment"
    # issue 4 quotes 2.142 s; with unlimited jerk (inf) ruckig 0.19.4 gives 2.13895 s here
    assert entry["duration"] == pytest.approx(2.1389, abs=2e-3)
    assert len(entry["segment_durations"]) == 3 and sum(entry["segment_durations"]) == pytest.approx(entry["duration"], rel=1e-12)
    assert entry["max_limit_ratio"] <= 1 + 1e-9  # exact peaks of the rebuilt piecewise cubic


def test_seed_001_optimized_durations(seed_001):
    entry = seed_001["methods"]["optimized_durations"]
    toppra = seed_001["methods"]["toppra"]["duration"]
    assert entry["status"] == "ok"
    assert entry["duration"] < seed_001["methods"]["uniform_scaling"]["duration"]
    assert abs(entry["duration"] / toppra - 1) < 0.10
    assert entry["breaks"][0] == pytest.approx(1.0) and len(entry["breaks"]) == 4
    # the NLP (planner.min_time.nlp) from the per-segment scaling start: never above it, the family's C2 kept
    assert entry["solver"] == "ipopt" and entry["solver_status"] == "Solve_Succeeded" and entry["continuity"] == "C2"
    assert entry["duration"] <= entry["start_duration"] < seed_001["methods"]["uniform_scaling"]["duration"]
    assert {(b["quantity"], b["segment"]) for b in entry["binding_limits"]} and all(b["ratio"] <= 1 + 1e-9 for b in entry["binding_limits"])


def test_seed_003_figures(seed_003):
    m = seed_003["methods"]
    assert m["uniform_scaling"]["duration"] == pytest.approx(2.4028, abs=1e-4)
    assert OPTIMUM_003 - 1e-4 <= m["toppra"]["raw_duration"] < 2.02
    # toppra's raw profile is 2.06 % over the acceleration limit in its last grid interval (exact; dense sampling
    # found 1.37 %): certified by k = sqrt(ratio), and still no faster than the straight-line optimum
    assert m["toppra"]["raw_max_limit_ratio"] == pytest.approx(1.0206, abs=1e-3)
    assert m["toppra"]["duration"] == pytest.approx(m["toppra"]["raw_duration"] * m["toppra"]["raw_max_limit_ratio"] ** 0.5, rel=1e-9)
    assert OPTIMUM_003 < m["toppra"]["duration"] < 2.04 and m["toppra"]["max_limit_ratio"] <= 1 + 1e-9
    assert m["ruckig"]["mode"] == "state_to_state"
    assert m["ruckig"]["duration"] == pytest.approx(2.0111, abs=1e-4)
    # one segment: the durations optimization reduces to uniform scaling
    assert m["optimized_durations"]["duration"] == pytest.approx(m["uniform_scaling"]["duration"], rel=1e-9)
    assert seed_003["fastest"] == "ruckig" and seed_003["fastest_same_path"] == "toppra"


def test_seed_003_toppra_reaches_the_line_optimum():
    entry = methods(SEED_003, methods=["toppra"], toppra={"gridpoints": 5000})["toppra"]
    assert OPTIMUM_003 - 1e-4 <= entry["raw_duration"] < OPTIMUM_003 + 0.002
    # the end interval's excess does not shrink with the grid: the certified duration stays ~1 % above
    assert OPTIMUM_003 < entry["duration"] < OPTIMUM_003 + 0.025 and entry["max_limit_ratio"] <= 1 + 1e-9


def _replanned_limits_met(body, breaks):
    plan = planner.plan({**body, "times": list(breaks)})
    return plan["limits_check"]["satisfied"], plan["duration"]


@pytest.mark.parametrize("body", [SEED_001, SEED_000_LIMITED, SEED_004_LIMITED], ids=["seed001", "seed000", "seed004"])
def test_optimized_durations_beat_uniform_and_meet_limits(body):
    m = methods(body, methods=["uniform_scaling", "optimized_durations"])
    entry = m["optimized_durations"]
    assert entry["status"] == "ok"
    assert entry["duration"] < 0.99 * m["uniform_scaling"]["duration"]
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    satisfied, duration = _replanned_limits_met(body, entry["breaks"])
    assert satisfied and duration == pytest.approx(entry["duration"])


def test_uniform_limits_bind_on_seed_000():
    plan = planner.plan(SEED_000_LIMITED)
    assert not plan["limits_check"]["satisfied"] or plan["time_scaling"]["factor"] != pytest.approx(1.0)


def test_failing_method_leaves_the_others():
    body = {**SEED_001, "limits": {"velocity": 250, "acceleration": 1000, "jerk": 1e-9}}
    result = min_time(body)
    m = result["methods"]
    assert m["ruckig"]["status"] == "failed" and "message" in m["ruckig"] and "duration" not in m["ruckig"]
    assert m["toppra"]["status"] == "not_applicable" and "jerk" in m["toppra"]["message"]  # it cannot honour jerk
    assert m["uniform_scaling"]["status"] == "ok"
    json.dumps(result, allow_nan=False)


def test_not_applicable_without_velocity_and_acceleration():
    m = methods(SEED_001 | {"limits": {"jerk": 1e5}}, methods=["toppra", "ruckig", "uniform_scaling"])
    assert m["toppra"]["status"] == "not_applicable" and m["ruckig"]["status"] == "not_applicable"
    assert m["uniform_scaling"]["status"] == "ok"
    assert list(m) == ["toppra", "ruckig", "uniform_scaling"]


def test_include_samples_shapes_and_finite():
    result = min_time({**SEED_003, "include_samples": True, "samples": 21})
    for entry in result["methods"].values():
        samples = entry["samples"]
        assert len(samples["time"]) == 21
        assert samples["time"][-1] == pytest.approx(entry["duration"])
        assert np.asarray(samples["velocity"]).shape == (21, 2)
    json.dumps(result, allow_nan=False)


def test_ruckig_per_segment_on_quintic_is_state_to_state():
    m = methods(SEED_003, methods=["ruckig"], ruckig={"mode": "per_segment"})
    assert m["ruckig"]["duration"] == pytest.approx(2.0111, abs=1e-4)


@pytest.mark.parametrize(
    "body, field",
    [
        ({k: v for k, v in SEED_001.items() if k != "limits"}, "limits"),
        ({**SEED_001, "methods": ["bang_bang"]}, "methods"),
        ({**SEED_001, "methods": ["toppra", "toppra"]}, "methods"),
        ({**SEED_001, "toppra": {"gridpoints": 3}}, "gridpoints"),
        ({**SEED_001, "toppra": {"gridpoints": 10**6}}, "gridpoints"),
        ({**SEED_001, "toppra": {"gridpoints": True}}, "gridpoints"),
        ({**SEED_001, "ruckig": {"mode": "cloud"}}, "mode"),
        ({**SEED_001, "limits": {}}, "limits"),
        ({**SEED_001, "include_samples": True, "samples": 50_000}, "samples"),
        ({**SEED_001, "unknown_field": 1}, "unknown_field"),
    ],
)
def test_invalid_bodies_name_the_field(body, field):
    with pytest.raises(planner.InvalidProblem) as error:
        min_time(body)
    assert field in error.value.message


def test_ruckig_targets_on_the_limit_after_scaling_are_accepted():
    # seed 000's scaled knot accelerations sit exactly on the limit (30); ruckig must not reject them
    entry = methods(SEED_000_LIMITED, methods=["ruckig"])["ruckig"]
    assert entry["status"] == "ok" and entry["max_limit_ratio"] <= 1 + 1e-9
    assert any("uniformly scaled" in note for note in entry["notes"])
