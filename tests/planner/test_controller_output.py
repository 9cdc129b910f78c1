"""Controller-ready output, for every family: exact boundary values, whole control periods, ROS 2 and CSV.

References: the body's own numbers (bit for bit), the polynomial evaluated (the written values must agree
with it within the solve's condition tolerance and be the only change), dense sampling for the peaks of the
stretched motion, and the period arithmetic itself.
"""

from __future__ import annotations

import csv
import io
import math
import struct

import numpy as np
import pytest

import planner
import problems
from planner import contract
from planner.plan import EXACT_TOLERANCE, exact_states, parse_problem

RNG_SEEDS = range(6)


def awkward(rng: np.random.Generator, size: int, scale: float = 1.0) -> list[float]:
    """Numbers whose evaluation rounds: random, not dyadic."""
    return (rng.uniform(-1, 1, size) * scale).round(7).tolist()


def family_bodies(seed: int) -> dict[str, dict]:
    """One body per family and boundary kind, two joints, awkward numbers (the seed picks them)."""
    rng = np.random.default_rng(seed)
    t0 = round(float(rng.uniform(0, 2)), 4)
    times = np.round(t0 + np.cumsum(rng.uniform(0.3, 1.7, 4)), 4).tolist()
    times = [t0, *times[:3]]
    knots = [awkward(rng, 2, 90) for _ in range(4)]
    return {
        "quintic": {
            "method": "quintic",
            "times": [times[0], times[3]],
            "start": {"position": knots[0], "velocity": awkward(rng, 2, 10), "acceleration": awkward(rng, 2, 10)},
            "goal": {"position": knots[3]},
        },
        "quintic_unit_goal": {"method": "quintic", "times": [0, 1.7], "start": {"position": 0}, "goal": {"position": 1}},
        "cubic_spline_clamped": {"method": "cubic_spline", "times": times, "positions": knots, "start_velocity": awkward(rng, 2, 10)},
        "cubic_spline_natural": {"method": "cubic_spline", "times": times, "positions": knots, "boundary": "natural"},
        "cubic_spline_periodic": {"method": "cubic_spline", "times": times, "positions": [*knots[:3], knots[0]], "boundary": "periodic"},
        "four_three_four": {
            "method": "four_three_four",
            "times": times,
            "positions": knots,
            "start_velocity": awkward(rng, 2, 10),
            "end_acceleration": awkward(rng, 2, 10),
        },
        "via_points_3": {"method": "via_points", "times": times, "positions": knots, "end_velocity": awkward(rng, 2, 10)},
        "via_points_5": {
            "method": "via_points",
            "times": times,
            "positions": knots,
            "degree": 5,
            "start_acceleration": awkward(rng, 2, 10),
            "end_acceleration": None,
        },
    }


def given_values(body: dict) -> dict[tuple[str, int], np.ndarray]:
    """{(end, order): (dof,)} read from the body by hand (what each family documents), positions included."""
    method, dof = body["method"], 2 if isinstance((body.get("positions") or [body.get("start", {}).get("position")])[0], list) else 1

    def vector(value):
        return np.broadcast_to(np.asarray(value, dtype=float), (dof,))

    if method == "quintic":
        given = {("start", 0): vector(body["start"]["position"]), ("end", 0): vector(body["goal"]["position"])}
        for end, key in (("start", "start"), ("end", "goal")):
            given[end, 1] = vector(body[key].get("velocity", 0.0))
            given[end, 2] = vector(body[key].get("acceleration", 0.0))
        return given
    given = {("start", 0): vector(body["positions"][0]), ("end", 0): vector(body["positions"][-1])}
    if method == "cubic_spline":
        boundary = body.get("boundary", "clamped")
        if boundary == "clamped":
            given["start", 1], given["end", 1] = vector(body.get("start_velocity", 0.0)), vector(body.get("end_velocity", 0.0))
        if boundary == "natural":
            given["start", 2] = given["end", 2] = vector(0.0)
        return given
    if method == "four_three_four":
        for end in ("start", "end"):
            given[end, 1] = vector(body.get(f"{end}_velocity", 0.0))
            given[end, 2] = vector(body.get(f"{end}_acceleration", 0.0))
        return given
    assert method == "via_points"
    for end in ("start", "end"):
        velocity = body.get(f"{end}_velocity", 0.0)
        if velocity is not None:
            given[end, 1] = vector(velocity)
        default = 0.0 if body.get("degree", 3) == 5 else None
        acceleration = body.get(f"{end}_acceleration", default)
        if acceleration is not None:
            given[end, 2] = vector(acceleration)
    return given


def bits(values) -> list[bytes]:
    """The IEEE-754 bits of each float (so 0.0 and -0.0 differ)."""
    return [struct.pack("<d", float(v)) for v in np.ravel(values)]


CASES = [(seed, name) for seed in RNG_SEEDS for name in family_bodies(0)]


@pytest.mark.parametrize(("seed", "name"), CASES)
@pytest.mark.parametrize("profile_format", ["columns", "ros2"])
def test_first_and_last_samples_and_knots_are_the_given_values_bit_for_bit(seed, name, profile_format):
    body = {**family_bodies(seed)[name], "samples": 9, "profile_format": profile_format}
    response = planner.plan(body)
    knots = response["knots"]
    quantities = ("position", "velocity", "acceleration")
    if profile_format == "columns":
        rows = {q: response["samples"][q] for q in quantities}
    else:
        points = response["samples"]["points"]
        rows = {q: [p[field] for p in points] for q, field in zip(quantities, ("positions", "velocities", "accelerations"))}
    for (end, order), value in given_values(body).items():
        index = 0 if end == "start" else -1
        assert bits(knots[quantities[order]][index]) == bits(value), (name, end, quantities[order])
        assert bits(rows[quantities[order]][index]) == bits(value), (name, end, quantities[order])
    if body["method"] != "quintic":  # every knot is a given position
        assert bits(knots["position"]) == bits(body["positions"])


@pytest.mark.parametrize(("seed", "name"), CASES)
def test_only_the_given_values_change_and_only_by_rounding(seed, name):
    """The served ends differ from the polynomial evaluated there by at most the solve's condition tolerance;
    every other sample and knot is the evaluated one, bit for bit."""
    body = {**family_bodies(seed)[name], "samples": 9}
    plan = planner.solve(body)
    response = contract.response(plan, lists=True)
    times = np.asarray(response["samples"]["time"])
    evaluated = plan.trajectory.sample(times, 3)
    served = np.array([response["samples"][q] for q in ("position", "velocity", "acceleration")])
    assert bits(served[:, 1:-1]) == bits(evaluated[:, 1:-1])
    h = plan.trajectory.intervals
    given = given_values(body)
    scale = max(float(np.max(np.abs(v))) * (h[0 if end == "start" else -1] ** order) for (end, order), v in given.items())
    for (end, order), value in given.items():
        index = 0 if end == "start" else -1
        miss = abs(evaluated[order, index] - value).max() * h[index] ** order
        assert miss <= EXACT_TOLERANCE * scale
    raw_knots = plan.trajectory.knot_states(3)
    changed = np.array(response["knots"]["position"]) != raw_knots[0]
    if body["method"] == "quintic":
        assert not changed.any() or changed[[0, -1]].any()
    free = [(o, e) for o in (1, 2) for e in ("start", "end") if (e, o) not in given]
    for order, end in free:  # a free boundary value is the evaluated one
        index = 0 if end == "start" else -1
        assert bits(np.array(response["knots"][("position", "velocity", "acceleration")[order]])[index]) == bits(raw_knots[order, index])


def test_the_issue_quintic_rounds_when_evaluated_and_is_exact_when_served():
    """A goal of 1 evaluates to a rounded value (the test would fail without the exact ends)."""
    misses = 0
    for duration in (0.7, 1.3, 1.7, 2.9, 3.1):
        body = {"method": "quintic", "times": [0.1, 0.1 + duration], "start": {"position": 0.3}, "goal": {"position": 1}, "samples": 5}
        plan = planner.solve(body)
        raw = plan.trajectory.sample(np.array([plan.trajectory.start_time, plan.trajectory.end_time]), 2)
        misses += int(raw[0, 1, 0] != 1.0) + int(raw[0, 0, 0] != 0.3) + int(raw[1, 0, 0] != 0.0) + int(raw[1, 1, 0] != 0.0)
        response = planner.plan(body)
        assert response["samples"]["position"][-1] == [1.0] and response["samples"]["position"][0] == [0.3]
        assert bits(response["samples"]["velocity"][0] + response["samples"]["velocity"][-1]) == bits([0.0, 0.0])
    assert misses > 0, "no case rounds: pick others"


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_scaled_ends_are_the_given_values_over_the_factor(seed):
    body = {**family_bodies(seed)["four_three_four"], "limits": {"velocity": 5, "acceleration": 20}, "time_scaling": "apply", "samples": 5}
    response = planner.plan(body)
    factor = response["time_scaling"]["factor"]
    for (end, order), value in given_values(body).items():
        index = 0 if end == "start" else -1
        expected = value * ((1.0 / factor) ** np.arange(3.0))[order]  # the scaling's own powers of 1/k (Plan.scaled)
        row = response["samples"][("position", "velocity", "acceleration")[order]][index]
        assert bits(row) == bits(expected)
        assert bits(response["knots"][("position", "velocity", "acceleration")[order]][index]) == bits(expected)


def test_a_value_the_motion_does_not_have_is_never_written():
    """exact_states writes a given value only where the evaluated one agrees with it."""
    problem = parse_problem({"method": "quintic", "times": [0, 1], "start": {"position": 0, "velocity": 1}, "goal": {"position": 1}})
    trajectory, _ = planner.FAMILIES["quintic"].solve(problem)
    states = trajectory.knot_states(3)
    states[1, 0, 0] += 1e-3  # as if the family's motion started at another velocity than the field says
    written, exact = exact_states(problem, trajectory, states)
    assert not exact[1, 0, 0] and written[1, 0, 0] == states[1, 0, 0]
    assert exact[0, :, 0].all() and exact[1, -1, 0] and exact[2, :, 0].all()


@pytest.mark.parametrize("name", sorted(n for n, p in problems.all_problems().items() if p["endpoint"] == "/v1/plan"))
def test_every_worked_plan_problem_ends_exactly_at_its_given_positions(name):
    """Every family with a worked problem (new families included as their problems are added)."""
    body = problems.body(name)
    problem = parse_problem(body)
    response = planner.plan(body)
    factor = response["time_scaling"]["factor"] if (response["time_scaling"] or {}).get("applied") else 1.0
    positions = problem.knot_positions
    if response["samples"].get("position") is not None:
        assert bits(response["samples"]["position"][0]) == bits(positions[0])
        assert bits(response["samples"]["position"][-1]) == bits(positions[-1])
    assert bits(response["knots"]["position"][0]) == bits(positions[0])
    assert bits(response["knots"]["position"][-1]) == bits(positions[-1])
    for (end, order), value in problem.boundary_derivatives().items():
        index = 0 if end == "start" else -1
        knot = response["knots"][("position", "velocity", "acceleration")[order]][index]
        assert bits(knot) == bits(np.asarray(value) * ((1.0 / factor) ** np.arange(3.0))[order])


# ---------- whole control periods ----------


def steps_within(times: np.ndarray, period: float, relative: float) -> bool:
    return bool(np.all(np.abs(np.diff(times) - period) <= relative * period))


@pytest.mark.parametrize("seed", RNG_SEEDS)
@pytest.mark.parametrize("period", [0.001, 0.004, 0.01])
def test_up_to_period_makes_every_step_exactly_one_period(seed, period):
    rng = np.random.default_rng(100 + seed)
    duration = float(rng.uniform(0.2, 3.5))
    body = {
        "method": "quintic",
        "times": [0, duration],
        "start": {"position": awkward(rng, 3, 90)},
        "goal": {"position": awkward(rng, 3, 90)},
        "sample_period": period,
        "duration_rounding": "up_to_period",
    }
    response = planner.plan(body)
    times = np.array(response["samples"]["time"])
    periods = math.ceil(duration / period)
    rounding = response["duration_rounding"]
    assert rounding["periods"] == periods and times.size == periods + 1
    assert steps_within(times, period, 1e-12)
    assert times[-1] == response["breaks"][-1] == period * periods == rounding["duration"]
    assert rounding["factor"] == pytest.approx(periods * period / duration, rel=1e-15) and rounding["factor"] >= 1
    assert rounding["unrounded_duration"] == duration
    without = planner.plan({**body, "duration_rounding": "none"})
    assert not steps_within(np.array(without["samples"]["time"]), period, 1e-9)  # the last step was irregular
    assert bits(response["samples"]["position"][-1]) == bits(body["goal"]["position"])  # ends still exact


def test_a_duration_already_whole_is_kept_with_factor_one():
    for duration, period in ((0.5, 0.001), (3.0, 0.01), (0.3, 0.1), (2.0, 0.004)):
        body = {"method": "cubic_spline", "times": [0, duration / 2, duration], "positions": [0, 1, 0], "sample_period": period}
        response = planner.plan({**body, "duration_rounding": "up_to_period"})
        assert response["duration_rounding"]["factor"] == 1.0
        assert response["duration_rounding"]["periods"] == round(duration / period)
        assert steps_within(np.array(response["samples"]["time"]), period, 1e-12)
        plain = planner.plan(body)
        assert np.array(response["samples"]["position"]) == pytest.approx(np.array(plain["samples"]["position"]), abs=1e-12)


def test_a_duration_below_one_period_becomes_one_period():
    response = planner.plan(
        {
            "method": "quintic",
            "times": [0, 0.00037],
            "start": {"position": 0},
            "goal": {"position": 1e-4},
            "sample_period": 0.001,
            "duration_rounding": "up_to_period",
        }
    )
    assert response["samples"]["time"] == [0.0, 0.001] and response["duration_rounding"]["periods"] == 1


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_the_stretched_motion_stays_within_the_limits_after_apply(seed):
    """apply first (the motion then meets its limits), then round up: the peaks only fall (dense sampling)."""
    body = {
        **family_bodies(seed)["cubic_spline_clamped"],
        "start_velocity": 0,
        "limits": {"velocity": [40, 55], "acceleration": [300, 250], "jerk": 4000},
        "time_scaling": "apply",
        "sample_period": 0.002,
        "duration_rounding": "up_to_period",
    }
    plan = planner.solve(body)
    scaled = planner.solve({**body, "duration_rounding": "none"})
    assert plan.time_scaling.applied and plan.time_scaling.factor == scaled.time_scaling.factor
    assert plan.duration == pytest.approx(math.ceil(scaled.duration / 0.002 - 1e-9) * 0.002, rel=1e-15)
    assert plan.limits_check.satisfied
    dense = np.linspace(plan.trajectory.start_time, plan.trajectory.end_time, 20001)
    limits = {"velocity": [40, 55], "acceleration": [300, 250], "jerk": [4000, 4000]}
    for order, quantity in ((1, "velocity"), (2, "acceleration"), (3, "jerk")):
        peak = np.abs(plan.trajectory(dense, nu=order)).max(axis=0)
        assert np.all(peak <= np.asarray(limits[quantity]) * (1 + 1e-9))
        assert np.all(peak <= np.abs(scaled.peaks[quantity][0]) * (1 + 1e-12))


def test_a_reported_scaling_is_restated_for_the_stretched_motion():
    body = {
        "method": "quintic",
        "times": [0, 1.2345],
        "start": {"position": 0},
        "goal": {"position": 90},
        "limits": {"velocity": 60},
        "sample_period": 0.01,
        "duration_rounding": "up_to_period",
    }
    rounded, plain = planner.plan(body), planner.plan({**body, "duration_rounding": "none"})
    stretch = rounded["duration_rounding"]["factor"]
    assert rounded["duration"] == pytest.approx(1.24, rel=1e-15) and stretch == pytest.approx(1.24 / 1.2345, rel=1e-15)
    assert rounded["time_scaling"]["factor"] * stretch == pytest.approx(plain["time_scaling"]["factor"], rel=1e-14)
    assert rounded["time_scaling"]["duration"] == plain["time_scaling"]["duration"]
    assert rounded["time_scaling"]["binding"]["time"] == pytest.approx(plain["time_scaling"]["binding"]["time"] * stretch, rel=1e-14)
    assert rounded["peaks"]["velocity"][0]["value"] == pytest.approx(plain["peaks"]["velocity"][0]["value"] / stretch, rel=1e-14)


def test_duration_rounding_needs_a_sample_period():
    with pytest.raises(planner.InvalidProblem, match="give sample_period"):
        planner.plan({"method": "quintic", "times": [0, 1], "start": {"position": 0}, "goal": {"position": 1}, "duration_rounding": "up_to_period"})
    with pytest.raises(planner.InvalidProblem, match="give sample_period"):
        planner.plan(
            {
                "method": "quintic",
                "times": [0, 1],
                "start": {"position": 0},
                "goal": {"position": 1},
                "samples": 5,
                "duration_rounding": "up_to_period",
            }
        )


def test_rounding_to_a_tiny_period_is_refused_by_the_caps():
    with pytest.raises(planner.InvalidProblem, match="above the caps"):
        planner.plan(
            {
                "method": "quintic",
                "times": [0, 100],
                "start": {"position": 0},
                "goal": {"position": 1},
                "sample_period": 1e-9,
                "duration_rounding": "up_to_period",
            }
        )


@pytest.mark.parametrize("count", [2, 3, 101, 1000])
def test_samples_n_gives_exactly_n_instants_with_both_ends(count):
    body = {"method": "cubic_spline", "times": [0.25, 1, 2.75], "positions": [0, 1, 0], "samples": count}
    times = planner.plan(body)["samples"]["time"]
    assert len(times) == count and times[0] == 0.25 and times[-1] == 2.75


# ---------- ROS 2 and CSV ----------


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_ros2_points_are_the_column_samples_with_exact_integer_times(seed):
    body = {**family_bodies(seed)["via_points_5"], "sample_period": 0.0013, "joint_names": ["shoulder", "elbow"]}
    columns = planner.plan(body)["samples"]
    ros2 = planner.plan({**body, "profile_format": "ros2"})["samples"]
    assert ros2["joint_names"] == ["shoulder", "elbow"]
    start = columns["time"][0]
    for i, point in enumerate(ros2["points"]):
        assert set(point) == {"positions", "velocities", "accelerations", "time_from_start"}
        sec, nanosec = point["time_from_start"]["sec"], point["time_from_start"]["nanosec"]
        assert type(sec) is int and type(nanosec) is int and 0 <= nanosec < 1_000_000_000
        assert abs(sec + nanosec * 1e-9 - (columns["time"][i] - start)) <= 1e-9
        assert bits(point["positions"]) == bits(columns["position"][i])
        assert bits(point["velocities"]) == bits(columns["velocity"][i])
        assert bits(point["accelerations"]) == bits(columns["acceleration"][i])
    assert ros2 == planner.plan({**body, "profile_format": "ros"})["samples"]


def parse_csv(text: str) -> tuple[list[str], np.ndarray]:
    rows = list(csv.reader(io.StringIO(text, newline="")))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_csv_holds_the_json_samples_bit_for_bit(seed):
    body = {**family_bodies(seed)["four_three_four"], "samples": 57}
    samples = planner.plan(body)["samples"]
    header, table = parse_csv(contract.csv_text(samples, ["base", "arm, upper"]))
    assert header == ["time [s]"] + [f"{j} {q}" for j in ("base", "arm, upper") for q in ("position", "velocity", "acceleration")]
    assert bits(table[:, 0]) == bits(samples["time"])
    for k, quantity in enumerate(("position", "velocity", "acceleration")):
        assert bits(table[:, 1 + k :: 3]) == bits(samples[quantity])


def test_rounding_notes_the_boundary_velocity_it_divides():
    body = {"method": "quintic", "times": [0, 0.8374], "start": {"position": 0, "velocity": 2}, "goal": {"position": 1}, "sample_period": 0.001}
    response = planner.plan({**body, "duration_rounding": "up_to_period"})
    rounding = response["duration_rounding"]
    assert rounding["periods"] == 838 and any("start velocity" in note for note in rounding["notes"])
    assert bits(response["samples"]["velocity"][0]) == bits([2.0 * (1.0 / rounding["factor"])])
    whole = planner.plan({**body, "times": [0, 0.838], "duration_rounding": "up_to_period"})["duration_rounding"]
    assert whole["factor"] == 1.0 and whole["notes"] == []


@pytest.mark.parametrize("method", ["trapezoidal", "double_s"])
@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_point_to_point_profiles_end_exactly_too(method, seed):
    """The profile families (when registered): positions and given velocities exact at both ends, on whole periods."""
    if method not in planner.FAMILIES:
        pytest.skip(f"{method} is not registered")
    rng = np.random.default_rng(200 + seed)
    start, goal = awkward(rng, 3, 2), awkward(rng, 3, 2)
    body = {
        "method": method,
        "positions": [start, goal],
        "start_velocity": [0.05, 0, 0],
        "limits": {"velocity": 1.1, "acceleration": 2.3, "jerk": 9.1},
        "sample_period": 0.001,
        "duration_rounding": "up_to_period",
    }
    response = planner.plan(body)
    samples = response["samples"]
    assert bits(samples["position"][0] + samples["position"][-1]) == bits(start + goal)
    assert bits(samples["velocity"][-1]) == bits([0.0] * 3)
    assert bits(samples["velocity"][0][1:]) == bits([0.0] * 2)
    assert steps_within(np.array(samples["time"]), 0.001, 1e-12)
    assert response["limits_check"]["satisfied"]
