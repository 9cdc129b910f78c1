"""The straight-line rest-to-rest path (planner.profiles.kernels, used by synchronization._fast_rest_to_rest) against the
general path (every joint's profile built, stretched and assembled one by one) on random time-synchronized minimum-time
moves: the same breaks, coefficients, degrees, exact peaks, knot states and binding phases, to 1e-12."""

import numpy as np
import pytest

import planner
from planner import analysis
from planner.profiles import synchronization

ORDERS = {"velocity": 1, "acceleration": 2, "jerk": 3}


def random_body(rng, method, dof):
    """A rest-to-rest move with random displacements (some tiny, some large) and limits."""
    start = rng.uniform(-2.0, 2.0, dof)
    scale = rng.choice([1e-3, 0.1, 1.0, 5.0], dof)
    goal = start + rng.choice([-1.0, 1.0], dof) * scale * rng.uniform(0.05, 1.0, dof)
    limits = {"velocity": rng.uniform(0.3, 3.0, dof).tolist(), "acceleration": rng.uniform(0.5, 10.0, dof).tolist()}
    if method == "double_s":
        limits["jerk"] = rng.uniform(5.0, 300.0, dof).tolist()
    return {"method": method, "positions": [start.tolist(), goal.tolist()], "limits": limits, "start_time": float(rng.uniform(0.0, 3.0))}


def general(body, monkeypatch):
    """planner.solve(body) with the fast path switched off."""
    with monkeypatch.context() as patch:
        patch.setattr(synchronization, "FAST", {})
        return planner.solve(body)


def known_peaks(body):
    """The exact peaks the family's solve knows from its builder (planner.families.family.Solution.peaks), or None."""
    family = planner.FAMILIES[body["method"]]
    return family.solve(family.request_model.model_validate(body)).peaks


def close(a, b, scale):
    return np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)), initial=0.0) <= 1e-12 * scale


@pytest.mark.parametrize("method", ["double_s", "trapezoidal"])
def test_fast_path_equals_the_general_path(method, monkeypatch):
    rng = np.random.default_rng(16 if method == "double_s" else 17)
    for _ in range(40):
        body = random_body(rng, method, int(rng.integers(1, 8)))
        fast_plan = planner.solve(body)
        assert known_peaks(body) is not None  # the fast path answered
        reference = general(body, monkeypatch)
        with monkeypatch.context() as patch:
            patch.setattr(synchronization, "FAST", {})
            assert known_peaks(body) is None  # ... and this one did not
        duration = reference.duration
        assert fast_plan.duration == pytest.approx(duration, rel=1e-12)
        assert fast_plan.trajectory.breaks.shape == reference.trajectory.breaks.shape
        assert close(fast_plan.trajectory.breaks, reference.trajectory.breaks, duration)
        assert fast_plan.trajectory.degrees.tolist() == reference.trajectory.degrees.tolist()
        reach = float(np.max(np.abs(reference.trajectory.coefficients)))
        assert close(fast_plan.trajectory.coefficients, reference.trajectory.coefficients, reach)
        for order, (fast_states, states) in enumerate(zip(fast_plan.knot_states, reference.knot_states)):
            assert close(fast_states, states, float(np.max(np.abs(states))) or 1.0), order
        assert (fast_plan.exact_knot_states == reference.exact_knot_states).all()
        general_peaks = analysis.peaks(reference.trajectory)
        for quantity, order in ORDERS.items():
            values, instants = fast_plan.peak_lists[quantity]
            expected, _ = general_peaks[quantity]
            size = float(np.max(np.abs(expected))) or 1.0
            assert close(np.abs(values), np.abs(expected), size), quantity
            # the fast path's instant has that value (ties between instants aside)
            at = np.array([reference.trajectory(t, nu=order)[j] for j, t in enumerate(instants)])
            assert close(np.abs(at), np.abs(expected), size), quantity
        phases, expected = fast_plan.solver["binding_phases"], reference.solver["binding_phases"]
        assert [(p["joint"], p["quantity"]) for p in phases] == [(p["joint"], p["quantity"]) for p in expected]
        times = [(p["start_time"], p["end_time"]) for p in phases]
        assert close(times, [(p["start_time"], p["end_time"]) for p in expected], duration)
        assert close(fast_plan.solver["minimum_durations"], reference.solver["minimum_durations"], duration)
        assert fast_plan.limits_check.satisfied == reference.limits_check.satisfied
