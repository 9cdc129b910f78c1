"""The minimum-time comparison on the profile families (trapezoidal, double_s): they are minimum-time under
their limits by construction, so Ruckig state to state must find the same duration, and optimized durations
has no knot times to choose."""

from __future__ import annotations

import pytest

import problems
from planner import solve
from planner.min_time import min_time


@pytest.fixture(scope="module")
def compared():
    body = problems.body("double-s-seven-joint-pick-and-place")
    return solve(body), min_time(body)["methods"]


def test_ruckig_state_to_state_finds_the_synchronized_double_s_duration(compared):
    plan, methods = compared
    ruckig = methods["ruckig"]
    assert ruckig["status"] == "ok" and ruckig["mode"] == "state_to_state"
    assert ruckig["duration"] == pytest.approx(plan.trajectory.duration, rel=1e-9)


def test_uniform_scaling_has_nothing_to_gain_and_optimized_durations_is_not_applicable(compared):
    plan, methods = compared
    assert methods["uniform_scaling"]["status"] == "ok"
    assert methods["uniform_scaling"]["factor"] == pytest.approx(1.0, abs=1e-9)  # some limit binds over a whole phase
    assert methods["optimized_durations"]["status"] == "not_applicable" and "no knot times" in methods["optimized_durations"]["message"]
