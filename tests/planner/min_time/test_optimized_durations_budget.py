"""optimized_durations honours its wall-time cap (issue 23 item 9): the reported solve time and the whole call's wall
time stay within the cap (max_wall_time_s or the request's time budget) and the answer is still verified.

The cases would run several times longer without the cap (by construction, not by the machine's speed): a
5000-knot spline whose per-segment scaling ends in 20 rounds and whose Nelder-Mead polish needs its (m + 1, m)
simplex and 200 evaluations (about 4-5 s; before, it ran into the cap and past it: 4.9-5.4 s for a 1 s cap), and a
jerk-limited one whose Ruckig start alone costs about 1 s after rounds that take 2-6 s uncapped (before: the start was
computed after the cap anyway). The tolerance (``cap_tolerance``) is what a stage's cost may exceed its prediction by
on a loaded machine. Each timed call starts after a full garbage collection: the test process's own (0.4-0.7 s on
this loaded machine, with hypothesis, casadi and numba loaded) is not the method's time."""

from __future__ import annotations

import gc
import time

import numpy as np
import pytest

from planner.min_time import min_time


def cap_tolerance(cap_s: float) -> float:
    """The documented tolerance on a cap [s]: 5 % of it or 0.25 s, whichever is larger."""
    return max(0.05 * cap_s, 0.25)


def long_spline(knots: int = 5000, dof: int = 2, jerk: bool = False, **options) -> dict:
    """A cubic spline through a random walk (above the NLP's 200 segments: per-segment scaling and the polish)."""
    rng = np.random.default_rng(9)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, knots - 1)])).round(4).tolist()
    positions = np.cumsum(rng.uniform(-1, 1, (knots, dof)), axis=0).round(4).tolist()
    limits = {"velocity": [2.0] * dof, "acceleration": [5.0] * dof, **({"jerk": [20.0] * dof} if jerk else {})}
    return {
        "method": "cubic_spline",
        "times": times,
        "positions": positions,
        "limits": limits,
        "methods": ["uniform_scaling", "optimized_durations"],
        "optimized_durations": options,
    }


def assert_verified_and_capped(result: dict) -> dict:
    """The anytime answer: ok, within the limits by its exact peaks, never above its start nor uniform scaling, and
    saying the cap stopped it."""
    uniform, entry = result["methods"]["uniform_scaling"], result["methods"]["optimized_durations"]
    assert entry["status"] == "ok", entry
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["duration"] <= entry["start_duration"] * (1 + 1e-12) <= uniform["duration"] * (1 + 1e-12)
    assert entry["duration"] < 0.9 * uniform["duration"]  # the rounds run did shorten it
    assert any("stopped at the wall-time cap" in note for note in entry["notes"]), entry["notes"]
    return entry


CASES = {
    "polish after 20 rounds": long_spline(max_iterations=20),
    "Ruckig start with a jerk limit": long_spline(jerk=True),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_reported_solve_time_is_within_max_wall_time_s(name):
    cap = 1.0
    body = {**CASES[name], "optimized_durations": {**CASES[name]["optimized_durations"], "max_wall_time_s": cap}}
    gc.collect()
    entry = assert_verified_and_capped(min_time(body))
    assert entry["solve_time_s"] <= cap + cap_tolerance(cap)


@pytest.mark.parametrize("name", list(CASES))
def test_the_whole_call_is_within_the_request_time_budget(name):
    budget = 1.5  # max_wall_time_s 15: the request's budget is the cap
    body = {**CASES[name], "optimized_durations": {**CASES[name]["optimized_durations"], "max_wall_time_s": 15.0}}
    gc.collect()
    started = time.perf_counter()
    result = min_time(body, time_budget_s=budget)
    elapsed = time.perf_counter() - started
    entry = assert_verified_and_capped(result)
    assert entry["solve_time_s"] <= elapsed <= budget + cap_tolerance(budget)
    assert any("the request's remaining time budget" in note for note in entry["notes"])


def test_the_answer_at_the_cap_is_the_best_verified_one_by_then():
    """A longer cap never answers longer than a shorter one on the same problem (the best verified so far, kept)."""
    body = long_spline(knots=1500, max_iterations=200)
    gc.collect()
    short = min_time({**body, "optimized_durations": {"max_wall_time_s": 0.3}})["methods"]["optimized_durations"]
    longer = min_time({**body, "optimized_durations": {"max_wall_time_s": 1.2}})["methods"]["optimized_durations"]
    for entry in (short, longer):
        assert entry["status"] == "ok" and entry["max_limit_ratio"] <= 1 + 1e-9
    assert short["solve_time_s"] <= 0.3 + cap_tolerance(0.3) and longer["solve_time_s"] <= 1.2 + cap_tolerance(1.2)
    assert longer["duration"] <= short["duration"] * (1 + 1e-12)
