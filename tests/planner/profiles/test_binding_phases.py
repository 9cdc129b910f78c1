"""Binding phases in the returned motion's time: after time_scaling "apply" (found again on the scaled motion) and after
duration_rounding "up_to_period" (stretched with it), checked against the returned motion's exact peaks."""

import numpy as np
import pytest

import planner

QUANTITY_ORDER = {"velocity": 1, "acceleration": 2, "jerk": 3}


def value_over(plan, phase, points=9):
    """The phase's quantity of its joint at `points` instants inside it, from the returned trajectory."""
    times = np.linspace(phase["start_time"], phase["end_time"], points + 2)[1:-1]
    return plan.trajectory(times, nu=QUANTITY_ORDER[phase["quantity"]])[:, phase["joint"]]


def test_applied_scaling_finds_the_phases_where_the_scaled_motion_binds():
    # a coast at 1 over 2 s with a velocity limit of 2: the scaling to the limits halves the time, the coast then binds
    body = {
        "method": "trapezoidal",
        "positions": [[0.0, 0.0], [2.0, 1.0]],
        "start_velocity": [1.0, 0.5],
        "end_velocity": [1.0, 0.5],
        "limits": {"velocity": [2.0, 2.0]},
        "duration": 2.0,
    }
    reported = planner.solve(body)
    assert reported.solver["binding_phases"] == []  # at 1 of 2: nothing binds before the scaling
    plan = planner.solve({**body, "time_scaling": "apply"})
    assert plan.time_scaling.factor == pytest.approx(0.5, rel=1e-12)
    assert plan.duration == pytest.approx(1.0, rel=1e-12)
    phases = plan.solver["binding_phases"]
    assert phases == [{"joint": 0, "quantity": "velocity", "start_time": 0.0, "end_time": pytest.approx(1.0, rel=1e-12)}]
    peak, instant = plan.peaks["velocity"]
    assert peak[0] == pytest.approx(2.0, rel=1e-12) and phases[0]["start_time"] <= instant[0] <= phases[0]["end_time"]
    assert np.allclose(value_over(plan, phases[0]), 2.0, rtol=1e-12)
    assert plan.solver["arrival_times"] == [0.0, pytest.approx(1.0, rel=1e-12)]


def test_period_rounding_stretches_the_phases_with_the_motion():
    body = {
        "method": "double_s",
        "positions": [[0.0, 0.0], [1.0, -2.0]],
        "limits": {"velocity": [1.0, 1.5], "acceleration": [2.0, 1.0], "jerk": 10.0},
        "sample_period": 0.01,
        "duration_rounding": "up_to_period",
    }
    unrounded = planner.solve({key: value for key, value in body.items() if key not in ("sample_period", "duration_rounding")})
    plan = planner.solve(body)
    factor = plan.duration_rounding.factor
    assert factor > 1.0 + 1e-4  # a real stretch (2.93 s to 2.94 s)
    phases, before = plan.solver["binding_phases"], unrounded.solver["binding_phases"]
    assert len(phases) == len(before) >= 4
    breaks = plan.trajectory.breaks
    peaks = {quantity: plan.peaks[quantity][0] for quantity in QUANTITY_ORDER}
    for phase, original in zip(phases, before, strict=True):
        # the phases are whole pieces of the returned motion, and the quantity there is its exact peak (limit / factor^order)
        assert np.min(np.abs(breaks - phase["start_time"])) <= 1e-12 * plan.duration
        assert np.min(np.abs(breaks - phase["end_time"])) <= 1e-12 * plan.duration
        assert phase["end_time"] - phase["start_time"] == pytest.approx(factor * (original["end_time"] - original["start_time"]), rel=1e-12)
        values = value_over(plan, phase)
        assert np.allclose(np.abs(values), abs(peaks[phase["quantity"]][phase["joint"]]), rtol=1e-9)
    assert phases[-1]["end_time"] == plan.trajectory.end_time
