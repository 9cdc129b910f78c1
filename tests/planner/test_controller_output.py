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
from fractions import Fraction

import numpy as np
import pytest

import planner
import problems
from planner import contract, formats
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
    trajectory = planner.FAMILIES["quintic"].solve(problem).trajectory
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


# ---------- position extremes at knots ----------


def test_an_extreme_at_a_rest_to_rest_end_is_the_goal_exactly():
    """The velocity's double root at the end is found some 1.5e-8 s early (9.99999999999996 at 1.99999997): it is the goal."""
    body = {"method": "quintic", "times": [0, 2], "start": {"position": [0, 5]}, "goal": {"position": [10, -3.7]}, "limits": {"position": [-20, 20]}}
    extremes = planner.plan(body)["position_extremes"]
    assert [(e["min"], e["min_time"], e["max"], e["max_time"]) for e in extremes] == [(0.0, 0.0, 10.0, 2.0), (-3.7, 2.0, 5.0, 0.0)]


@pytest.mark.parametrize("seed", RNG_SEEDS)
@pytest.mark.parametrize("name", ["quintic", "four_three_four", "cubic_spline_clamped", "via_points_5", "trapezoidal", "double_s"])
def test_position_extremes_never_fall_short_of_a_knot_and_carry_it_exactly(seed, name):
    rng = np.random.default_rng(300 + seed)
    profile = {"positions": [awkward(rng, 2, 2), awkward(rng, 2, 2)], "limits": {"velocity": 1.1, "acceleration": 2.3, "jerk": 9.1}}
    bodies = {**family_bodies(seed), "trapezoidal": {"method": "trapezoidal", **profile}, "double_s": {"method": "double_s", **profile}}
    body = {**bodies[name], "limits": {**bodies[name].get("limits", {}), "position": [-1e3, 1e3]}}
    response = planner.plan(body)
    breaks = response["breaks"]
    knots = np.array(response["knots"]["position"])
    for extreme in response["position_extremes"]:
        j = extreme["joint"]
        assert extreme["max"] >= knots[:, j].max() and extreme["min"] <= knots[:, j].min()
        for side in ("min", "max"):
            if extreme[f"{side}_time"] in breaks:  # at a knot: the knot's own value
                assert extreme[side] == knots[breaks.index(extreme[f"{side}_time"]), j]
            else:  # inside a segment: not a rounding step away from a knot
                nearest = min(breaks, key=lambda b: abs(b - extreme[f"{side}_time"]))
                assert abs(nearest - extreme[f"{side}_time"]) > 1e-6 or abs(extreme[side] - knots[breaks.index(nearest), j]) > 1e-9


def test_a_peak_at_a_given_boundary_velocity_is_that_velocity_exactly():
    """The polynomial gives 1.6236628999999998 at the start for the given 1.6236629: the peak is the body's value."""
    body = {
        "method": "quintic",
        "times": [0.3, 2.8693],
        "start": {"position": 0, "velocity": 1.6236629, "acceleration": -0.1533471},
        "goal": {"position": -0.01816, "velocity": -0.1},
    }
    peak = planner.plan(body)["peaks"]["velocity"][0]
    assert (peak["value"], peak["time"]) == (1.6236629, 0.3)


@pytest.mark.parametrize("seed", RNG_SEEDS)
@pytest.mark.parametrize("name", ["quintic", "four_three_four", "cubic_spline_clamped", "via_points_5"])
@pytest.mark.parametrize("scaling", ["report", "apply"])
def test_velocity_and_acceleration_peaks_at_the_ends_are_the_end_states(seed, name, scaling):
    """At the ends the knot states are the body's values (or the family's rest): a peak there is that value, at that
    instant. Interior knot states are evaluations like the peaks' own (left or right segment), equal to rounding."""
    body = {**family_bodies(seed)[name], "limits": {"velocity": 1e3, "acceleration": 1e4}, "time_scaling": scaling}
    response = planner.plan(body)
    breaks = response["breaks"]
    for quantity in ("velocity", "acceleration"):
        knots = np.array(response["knots"][quantity])
        for peak in response["peaks"][quantity]:
            j, value, at = peak["joint"], peak["value"], peak["time"]
            assert abs(value) >= np.abs(knots[[0, -1], j]).max()
            for end in (0, -1):
                if abs(at - breaks[end]) <= 1e-6 * (breaks[-1] - breaks[0]):
                    assert (value, at) == (knots[end, j], breaks[end]) or abs(value - knots[end, j]) > 1e-9 * abs(value)
            if at in breaks[1:-1]:
                assert value == pytest.approx(knots[breaks.index(at), j], rel=1e-12)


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
    assert times[-1] == response["breaks"][-1] == float(Fraction(repr(period)) * periods) == rounding["duration"]  # the decimal, rounded once
    assert rounding["factor"] == pytest.approx(periods * period / duration, rel=1e-15) and rounding["factor"] >= 1
    assert rounding["unrounded_duration"] == duration
    without = planner.plan({**body, "duration_rounding": "none"})
    assert not steps_within(np.array(without["samples"]["time"]), period, 1e-9)  # the last step was irregular
    assert bits(response["samples"]["position"][-1]) == bits(body["goal"]["position"])  # ends still exact


def exact_decimal_instants(t0: float, step: Fraction, count: int) -> list[float]:
    """The reference of the README's rule: t0 + k step on the shortest decimals, exact (Fraction), rounded once to a float."""
    return [float(Fraction(repr(t0)) + k * step) for k in range(count)]


@pytest.mark.parametrize(
    ("t0", "period", "duration"), [(0, 0.3, 1.5), (1.1, 0.1, 1.0), (-0.7, 0.01, 1.37), (0.123, 0.0013, 0.9), (2.5, 0.004, 3.316)]
)
def test_sample_period_instants_are_the_exact_decimals_rounded_once(t0, period, duration):
    end = float(Fraction(repr(t0)) + Fraction(repr(duration)))
    body = {"method": "quintic", "times": [t0, end], "start": {"position": 0}, "goal": {"position": 10}, "sample_period": period}
    times = planner.plan(body)["samples"]["time"]
    steps = math.floor(duration / period * (1 + 1e-12))
    expected = exact_decimal_instants(t0, Fraction(repr(period)), steps + 1)
    assert times[: steps + 1] == expected
    assert times[-1] == end
    if (t0, period) == (0, 0.3):
        assert times[3] == 0.9 and 3 * 0.3 == 0.8999999999999999  # the float product would not be


@pytest.mark.parametrize(("t0", "end", "count"), [(0, 1, 11), (1.1, 2.1, 11), (0.25, 2.75, 101), (-3, 4.2, 37)])
def test_evenly_spaced_instants_are_the_exact_rationals_rounded_once(t0, end, count):
    body = {"method": "quintic", "times": [t0, end], "start": {"position": 0}, "goal": {"position": 10}, "samples": count}
    times = planner.plan(body)["samples"]["time"]
    step = (Fraction(repr(float(end))) - Fraction(repr(float(t0)))) / (count - 1)
    assert times == exact_decimal_instants(float(t0), step, count)
    if (t0, end) == (0, 1):
        assert times[3] == 0.3 and times[7] == 0.7


@pytest.mark.parametrize("seed", RNG_SEEDS)
def test_instant_grids_are_the_exact_decimals_on_random_short_decimals(seed):
    """planner.sampling's two grids against Fraction arithmetic, for decimals of 1 to 7 places (numpy floats too)."""
    from planner.sampling import even_instants, period_instant, period_instants

    rng = np.random.default_rng(seed)
    for _ in range(50):
        t0 = round(float(rng.uniform(-50, 50)), int(rng.integers(0, 5)))
        period = round(float(rng.uniform(1e-3, 0.5)), int(rng.integers(3, 8))) or 0.001
        count = int(rng.integers(2, 200))
        grid = period_instants(np.float64(t0), period, count).tolist()
        assert grid == exact_decimal_instants(t0, Fraction(repr(period)), count)
        assert grid[-1] == period_instant(t0, period, count - 1)
        end = round(t0 + float(rng.uniform(0.1, 20)), int(rng.integers(0, 5)))
        step = (Fraction(repr(end)) - Fraction(repr(t0))) / (count - 1)
        assert even_instants(t0, np.float64(end), count).tolist() == exact_decimal_instants(t0, step, count)


def test_instants_of_long_decimals_keep_the_float_formula():
    """A computed end of 17 digits has no short decimal: the instants are t0 + k dt in floats, as before."""
    end = 1.7000000000000002
    body = {"method": "quintic", "times": [0, end], "start": {"position": 0}, "goal": {"position": 1}, "samples": 5}
    times = planner.plan(body)["samples"]["time"]
    assert times == [*(np.arange(4.0) * (end / 4)).tolist(), end]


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
    header, table = parse_csv(formats.csv_text(samples, ["base", "arm, upper"]))
    assert header == ["time [s]"] + [f"{j} {q}" for j in ("base", "arm, upper") for q in ("position", "velocity", "acceleration")]
    assert bits(table[:, 0]) == bits(samples["time"])
    for k, quantity in enumerate(("position", "velocity", "acceleration")):
        assert bits(table[:, 1 + k :: 3]) == bits(samples[quantity])


FORMULA_NAMES = ["=cmd|' /C calc'!A0", "+SUM(1)", "-2+3", "@SUM(1)", "\uff1dcmd", "'quoted"]


def test_csv_header_cells_a_spreadsheet_would_run_start_with_an_apostrophe():
    """OWASP's CSV-injection rule: a cell starting with = + - @ (or their full-width forms) is escaped with a leading '; a name
    already starting with ' gets one more, so the escaped cells stay distinct from the names."""
    samples = {"time": [0.0], "position": [[0.0] * 7], "velocity": [[0.0] * 7], "acceleration": [[0.0] * 7]}
    header, _ = parse_csv(formats.csv_text(samples, [*FORMULA_NAMES, "plain"]))
    cells = header[1::3]
    assert cells == [f"'{name} position" for name in FORMULA_NAMES] + ["plain position"]
    assert len(set(header)) == len(header)


@pytest.mark.parametrize("name", ["a\tb", "tab\t", "nul\x00", "line\u2028", "para\u2029", "cr\r", "lf\n", "\u202eevil", "zero\u200bwidth"])
def test_joint_names_with_control_characters_are_refused_naming_the_character(name):
    body = {**family_bodies(0)["quintic"], "joint_names": [name, "elbow"]}
    with pytest.raises(planner.InvalidProblem) as refused:
        planner.plan(body)
    error = refused.value.errors[0]
    assert error["loc"][-1] == "joint_names" and error["type"] == "joint_name_character"
    bad = next(c for c in name if not c.isalnum())
    assert f"U+{ord(bad):04X}" in error["msg"] and "joint_names[0]" in error["msg"] and "printable" in error["msg"]


def test_repeated_joint_names_are_refused_naming_both_places():
    body = {**family_bodies(0)["quintic"], "joint_names": ["arm", "arm"]}
    with pytest.raises(planner.InvalidProblem) as refused:
        planner.plan(body)
    error = refused.value.errors[0]
    assert error["type"] == "joint_name_repeated" and "joint_names[1] 'arm' repeats joint_names[0]" in error["msg"]
    assert planner.plan({**body, "joint_names": ["arm", "Arm"], "samples": 2})["dof"] == 2  # names are case-sensitive, as ROS's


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


def test_exact_ends_write_the_given_values_into_the_first_and_last_samples_only():
    """exact_ends (a compiled pass) is the masked copy of the knot states into the first and last samples, the
    jerk row and the inner samples untouched; with one sample (a standstill) the last knot's values win."""
    from planner.contract import exact_ends

    rng = np.random.default_rng(4)
    for samples, knots, dof in ((5, 3, 2), (1, 2, 3), (2, 6, 1)):
        sampled, states = rng.normal(size=(4, samples, dof)), rng.normal(size=(3, knots, dof))
        exact = rng.random((3, knots, dof)) < 0.5
        expected = sampled.copy()
        for sample, knot in ((0, 0), (-1, -1)):
            expected[:3, sample][exact[:, knot]] = states[:, knot][exact[:, knot]]
        exact_ends(sampled, states, exact)
        assert np.array_equal(sampled, expected)
