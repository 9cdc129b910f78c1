"""optimized_durations as an NLP (planner.min_time.nlp): verified answers, the start, the cache, the cap.

References: the exact peaks of the family re-planned on the returned breaks (planner.plan), dense sampling of
that plan, the uniform-scaling and per-segment-scaling durations of the same run, and the Nelder-Mead polish
that answered before the NLP (an independent search over the same durations)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import planner
from planner.min_time import min_time, nlp, parse_min_time
from planner.min_time.method import MethodContext
from planner.min_time.nlp import exchange
from planner.min_time.normalization import Normalization
from planner.min_time.optimized_durations import METHOD, Budget, _polish
from planner.min_time.replanning import replan
from planner.min_time.uniform import segment_factors
from planner.plan import solve
from tests.seeds import SEED_000_LIMITED, SEED_001, SEED_003, SEED_004_LIMITED

ORDERS = {"velocity": 1, "acceleration": 2, "jerk": 3}


def random_spline(seed: int, dof: int, knots: int, family: str = "cubic_spline", **extra) -> dict:
    """A random problem with fixed seed: times 0.5..1.5 s apart, positions a random walk, per-joint limits."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(np.concatenate([[0.0], rng.uniform(0.5, 1.5, knots - 1)])).round(3)
    positions = np.cumsum(rng.uniform(-1, 1, (knots, dof)), axis=0).round(4)
    limits = {"velocity": rng.uniform(0.5, 2, dof).round(3).tolist(), "acceleration": rng.uniform(1, 5, dof).round(3).tolist()}
    return {"method": family, "times": times.tolist(), "positions": positions.tolist(), "limits": limits, **extra}


def jerk_limited(body: dict) -> dict:
    return {**body, "limits": {**body["limits"], "jerk": [20.0] * len(body["limits"]["velocity"])}}


PROBLEMS = {
    "seed001": SEED_001,
    "seed000": SEED_000_LIMITED,
    "seed004 via degree 3 (free accelerations)": SEED_004_LIMITED,
    "2x3 spline": random_spline(21, 2, 3),
    "2x5 spline": random_spline(22, 2, 5),
    "3x6 periodic-free spline": random_spline(23, 3, 6),
    "2x5 via degree 5 with jerk": jerk_limited(random_spline(24, 2, 5, "via_points", degree=5)),
}


def run(body: dict) -> dict:
    result = min_time({**body, "methods": ["uniform_scaling", "optimized_durations"]})
    return result["methods"]


@pytest.fixture(scope="module")
def answers():
    return {name: run(body) for name, body in PROBLEMS.items()}


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_every_ok_answer_is_within_the_limits_by_exact_peaks_and_dense_sampling(answers, name):
    body, entry = PROBLEMS[name], answers[name]["optimized_durations"]
    assert entry["status"] == "ok" and entry["solver"] == "ipopt", entry
    plan = solve(parse_min_time(body).with_times(entry["breaks"]), time_scaling="none").trajectory
    times = np.linspace(plan.start_time, plan.end_time, 200_001)
    for quantity, limit in body["limits"].items():
        order = ORDERS[quantity]
        limit = np.broadcast_to(np.asarray(limit, dtype=float), (plan.dof,))
        peak, _ = plan.peaks((order,))
        assert np.all(np.abs(peak[0]) <= limit * (1 + 1e-9)), (quantity, np.abs(peak[0]) / limit)
        sampled = np.abs(plan(times, order)).max(axis=0)
        assert np.all(sampled <= limit * (1 + 1e-9)), (quantity, sampled / limit)
    assert entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["max_limit_ratio"] > 1 - 1e-6  # minimum time: some limit binds
    assert entry["binding_limits"] and all(b["ratio"] >= 1 - 1e-6 for b in entry["binding_limits"])


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_never_above_the_start_and_strictly_below_uniform_scaling(answers, name):
    entry, uniform = answers[name]["optimized_durations"], answers[name]["uniform_scaling"]["duration"]
    assert entry["duration"] <= entry["start_duration"] * (1 + 1e-12)
    assert entry["start_duration"] <= uniform * (1 + 1e-12)
    assert entry["duration"] < uniform * (1 - 1e-3)  # every problem here has two segments or more


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_replanning_on_the_returned_breaks_gives_the_returned_trajectory(name):
    body = PROBLEMS[name]
    result = min_time({**body, "methods": ["optimized_durations"], "include_samples": True, "samples": 301})
    entry = result["methods"]["optimized_durations"]
    plan = planner.plan({**body, "times": entry["breaks"]})
    assert plan["duration"] == pytest.approx(entry["duration"], rel=1e-12)
    trajectory = solve(parse_min_time(body).with_times(entry["breaks"]), time_scaling="none").trajectory
    samples = entry["samples"]
    for order, quantity in enumerate(("position", "velocity", "acceleration")):
        expected = trajectory(np.asarray(samples["time"]), order)
        scale = max(1.0, float(np.abs(expected).max()))
        assert np.abs(np.asarray(samples[quantity]) - expected).max() <= 1e-9 * scale, quantity


def test_the_nlp_is_at_least_as_good_as_nelder_mead_on_the_durations():
    """The search before the NLP (bounded Nelder-Mead on log h from the same start), run long here."""
    for body in (SEED_001, random_spline(22, 2, 5)):
        request = parse_min_time(body)
        trajectory = solve(request, time_scaling="none").trajectory
        normalization = Normalization.of(trajectory, request.limit_arrays)
        scaled = trajectory.scale_time(normalization.uniform_factor)

        def factors(candidate, normalization=normalization):
            return segment_factors(normalization.motion(candidate), normalization.limits)

        def feasible(candidate, normalization=normalization):
            return normalization.limit_ratio(normalization.motion(candidate)) <= 1 + 1e-9

        polished = _polish(request, trajectory.start_time, factors, feasible, np.diff(scaled.breaks), Budget(time.perf_counter() + 60), 4000)
        assert polished is not None
        entry = run(body)["optimized_durations"]
        assert entry["duration"] <= polished[0].sum() * (1 + 1e-6)


def test_the_cached_structure_is_reused_and_no_graph_is_built_per_request():
    nlp.clear_nlp_cache()
    before = nlp.BUILDS[0]
    first = run(random_spline(31, 2, 5))["optimized_durations"]
    assert nlp.BUILDS[0] == before + 1
    # other positions, times and limits, the same structure: the same graph
    second = run(random_spline(32, 2, 5))["optimized_durations"]
    assert nlp.BUILDS[0] == before + 1
    assert first["solver"] == second["solver"] == "ipopt" and first["duration"] != second["duration"]
    # another knot count is another structure
    run(random_spline(33, 2, 6))
    assert nlp.BUILDS[0] == before + 2
    # another set of limited quantities too
    run(jerk_limited(random_spline(33, 2, 6)))
    assert nlp.BUILDS[0] == before + 3


@pytest.mark.parametrize("cached", [False, True], ids=["cold", "cached"])
def test_a_wall_time_cap_of_50_ms_still_returns_a_feasible_answer_or_says_why(cached):
    body = random_spline(41, 7, 20)
    if cached:
        run(body)
    else:
        nlp.clear_nlp_cache()
    m = min_time({**body, "methods": ["uniform_scaling", "optimized_durations"], "optimized_durations": {"max_wall_time_s": 0.05}})["methods"]
    entry = m["optimized_durations"]
    if entry["status"] == "ok":
        assert entry["max_limit_ratio"] <= 1 + 1e-9
        assert entry["duration"] <= m["uniform_scaling"]["duration"] * (1 + 1e-12)
        capped = [n for n in entry.get("notes", []) if "wall-time cap" in n or "not enough time" in n]
        assert capped or entry["solver_status"] == "Solve_Succeeded", entry
    else:
        assert entry["message"]


def test_a_smoothness_weight_trades_time_for_the_familys_cost():
    body = random_spline(22, 2, 5)
    fast = run(body)["optimized_durations"]
    smooth = run({**body, "optimized_durations": {"weight_smoothness": 1.0}})["optimized_durations"]
    assert smooth["status"] == "ok" and smooth["max_limit_ratio"] <= 1 + 1e-9
    assert smooth["duration"] >= fast["duration"] * (1 - 1e-9)

    def cost(breaks):  # the cubic spline's own cost: the integral of the squared acceleration [units^2 / s^3]
        trajectory = solve(parse_min_time(body).with_times(breaks), time_scaling="none").trajectory
        times = np.linspace(trajectory.start_time, trajectory.end_time, 100_001)
        return float((trajectory(times, 2) ** 2).sum() * (times[1] - times[0]))

    assert cost(smooth["breaks"]) < cost(fast["breaks"])


def test_where_the_nlp_does_not_apply_it_says_so(monkeypatch):
    monkeypatch.setattr(exchange, "NLP_MAX_SEGMENTS", 2)
    m = run(SEED_001)
    entry = m["optimized_durations"]
    assert entry["status"] == "ok" and entry["solver"] == "nelder_mead" and entry["max_limit_ratio"] <= 1 + 1e-9
    assert entry["duration"] < m["uniform_scaling"]["duration"]
    assert any("3 segments is above the NLP's 2" in note for note in entry["notes"])


def test_free_knot_states_names_the_families_that_have_it():
    """A family without free knot states (quintic, four_three_four) keeps its own continuity and the note names the
    registry's families that have them; with them (via_points) the knot states are free."""
    for body in (SEED_003, SEED_000_LIMITED):
        entry = run({**body, "optimized_durations": {"free_knot_states": True}})["optimized_durations"]
        assert entry["status"] == "ok" and "knot_velocities" not in entry
        method = body["method"]
        assert f"free_knot_states applies to cubic_spline and via_points, not {method}: the family's own continuity" in entry["notes"]
    free = run({**SEED_004_LIMITED, "optimized_durations": {"free_knot_states": True}})["optimized_durations"]
    assert not any("free_knot_states applies to" in note for note in free.get("notes", []))


def test_the_method_reports_its_continuity():
    assert run(SEED_001)["optimized_durations"]["continuity"] == "C2"
    assert run(PROBLEMS["2x5 via degree 5 with jerk"])["optimized_durations"]["continuity"] == "C4"


def test_the_replan_of_the_method_is_the_familys_own():
    request = parse_min_time(SEED_001)
    trajectory = solve(request, time_scaling="none").trajectory
    normalization = Normalization.of(trajectory, request.limit_arrays)
    context = MethodContext(request, trajectory, normalization, baseline=trajectory.scale_time(normalization.uniform_factor))
    result = METHOD.run(context)
    again = replan(request, trajectory.start_time, np.diff(result.entry["breaks"]))
    assert np.abs(again.coefficients - result.profile.coefficients).max() <= 1e-9 * np.abs(again.coefficients).max()


FREE = {
    "2x5 spline": random_spline(22, 2, 5),
    "2x5 spline b": random_spline(17, 2, 5),
    "2x4 via degree 5 with jerk": jerk_limited(random_spline(25, 2, 4, "via_points", degree=5)),
}


@pytest.mark.parametrize("name", list(FREE))
def test_free_knot_states_meet_the_limits_pass_the_knots_and_are_never_slower(name):
    body = FREE[name]
    fixed = run(body)["optimized_durations"]
    result = min_time(
        {
            **body,
            "methods": ["uniform_scaling", "optimized_durations"],
            "optimized_durations": {"free_knot_states": True},
            "include_samples": True,
            "samples": 10_000,
        }
    )
    entry = result["methods"]["optimized_durations"]
    assert entry["status"] == "ok" and entry["max_limit_ratio"] <= 1 + 1e-9
    # the freedom pays on every one of these (measured 5.6 %, 14 %, 9.4 % shorter)
    assert entry["duration"] < fixed["duration"] * (1 - 0.02) and "knot_velocities" in entry
    degree = body.get("degree", 3)
    assert entry["continuity"] == ("C1" if degree == 3 else "C2")
    # rebuild the Hermite spline from its knots and returned knot states: the same motion (scipy's Hermite form)
    from scipy.interpolate import BPoly

    breaks = np.asarray(entry["breaks"])
    positions = np.asarray(body["positions"], dtype=float).reshape(breaks.size, -1)
    states = [positions, np.asarray(entry["knot_velocities"])] + ([np.asarray(entry["knot_accelerations"])] if degree == 5 else [])
    samples = entry["samples"]
    times = np.asarray(samples["time"])
    for joint in range(positions.shape[1]):
        spline = BPoly.from_derivatives(breaks, [[s[i, joint] for s in states] for i in range(breaks.size)])
        for order, quantity in enumerate(("position", "velocity", "acceleration")):
            expected = spline(times, order)
            got = np.asarray(samples[quantity])[:, joint]
            assert np.abs(got - expected).max() <= 1e-9 * max(1.0, np.abs(expected).max()), (joint, quantity)
    # dense sampling against the limits (the samples are the returned motion)
    for quantity in ("velocity", "acceleration"):
        limit = np.asarray(body["limits"][quantity], dtype=float)
        assert np.all(np.abs(np.asarray(samples[quantity])).max(axis=0) <= limit * (1 + 1e-9)), quantity


def test_free_knot_states_on_another_family_says_it_does_not_apply():
    m = run({**SEED_000_LIMITED, "optimized_durations": {"free_knot_states": True}})
    entry = m["optimized_durations"]
    assert entry["status"] == "ok" and entry["continuity"] == "C2" and "knot_velocities" not in entry
    assert any("free_knot_states applies to cubic_spline and via_points, not four_three_four" in note for note in entry["notes"])


@pytest.mark.parametrize("name", list(FREE))
def test_the_free_answer_passes_its_knots_exactly_with_continuous_knot_states(name):
    body = {**FREE[name], "optimized_durations": {"free_knot_states": True}}
    request = parse_min_time(body)
    trajectory = solve(request, time_scaling="none").trajectory
    normalization = Normalization.of(trajectory, request.limit_arrays)
    context = MethodContext(request, trajectory, normalization, baseline=trajectory.scale_time(normalization.uniform_factor))
    result = METHOD.run(context)
    assert "knot_velocities" in result.entry
    motion = result.profile
    p = 1 if body.get("degree", 3) == 3 else 2
    c, h = motion.coefficients, motion.intervals  # (m, dof, 2p+2) in tau; (m,)
    k = np.arange(c.shape[2])
    positions = np.asarray(body["positions"], dtype=float).reshape(h.size + 1, -1)
    scale = np.abs(positions).max()
    assert np.abs(c[:, :, 0] - positions[:-1]).max() <= 1e-12 * scale  # segment starts
    assert np.abs(c.sum(axis=2) - positions[1:]).max() <= 1e-12 * scale  # segment ends
    for r in range(1, p + 1):  # derivatives 1..p continuous at the interior knots
        falling = np.array([np.prod(np.arange(j - r + 1, j + 1)) if j >= r else 0.0 for j in k])
        start = c[:, :, r] * np.prod(np.arange(1, r + 1)) / h[:, None] ** r
        end = (c * falling).sum(axis=2) / h[:, None] ** r
        assert np.abs(end[:-1] - start[1:]).max() <= 1e-9 * np.abs(start).max(), r
    # the given boundary velocities (0 here) are met exactly
    assert np.abs(c[0, :, 1]).max() <= 1e-12 * scale and np.abs((c[-1] * k).sum(axis=1)).max() <= 1e-12 * scale


@pytest.mark.parametrize(
    "options, message",
    [
        ({"weight_smoothness": -1}, "optimized_durations.weight_smoothness: Input should be greater than or equal to 0"),
        ({"weight_smoothness": 1e9}, "optimized_durations.weight_smoothness: Input should be less than or equal to 1000"),
        ({"free_knot_states": "yes"}, "optimized_durations.free_knot_states: Input should be a valid boolean"),
    ],
)
def test_bad_options_are_refused_naming_the_field(options, message):
    from planner.errors import InvalidProblem

    with pytest.raises(InvalidProblem) as raised:
        min_time({**SEED_001, "optimized_durations": options})
    assert message in raised.value.message


@pytest.mark.parametrize("free", [False, True], ids=["family", "free_knot_states"])
def test_position_bounds_are_nlp_constraints_and_are_met(free):
    body = random_spline(22, 2, 5)  # unbounded, joint 1 overshoots its largest knot (1.76) to 2.021
    unbounded = run({**body, "optimized_durations": {"free_knot_states": free}})["optimized_durations"]
    bounded_body = {**body, "limits": {**body["limits"], "position": [[-1.0, 1.0], [0.0, 1.95]]}, "optimized_durations": {"free_knot_states": free}}
    m = run(bounded_body)
    entry = m["optimized_durations"]
    assert entry["status"] == "ok" and entry["solver"] == "ipopt", entry
    assert entry["duration"] < m["uniform_scaling"]["duration"]
    assert entry["duration"] >= unbounded["duration"] * (1 - 1e-9)  # a constraint more
    result = min_time({**bounded_body, "methods": ["optimized_durations"], "include_samples": True, "samples": 10_000})
    positions = np.asarray(result["methods"]["optimized_durations"]["samples"]["position"])
    assert positions[:, 1].max() <= 1.95 * (1 + 1e-9) and positions[:, 1].max() > 1.95 - 0.01  # the bound binds


def _context(body: dict) -> MethodContext:
    request = parse_min_time(body)
    trajectory = solve(request, time_scaling="none").trajectory
    normalization = Normalization.of(trajectory, request.limit_arrays)
    return MethodContext(request, trajectory, normalization, baseline=trajectory.scale_time(normalization.uniform_factor))


def test_toppra_knot_timing_passes_the_knots_at_its_arrival_times():
    from planner.min_time import toppra_method

    context = _context(random_spline(22, 2, 5))
    path = context.normalization.path(context.trajectory)
    retiming = toppra_method.retime(context.trajectory, context.normalization, 200)
    times, states = toppra_method.knot_timing(retiming, path, 2)
    assert times[0] == 0.0 and times[-1] == retiming.motion.duration and np.all(np.diff(times) > 0)
    # the retimed motion q(s(t)) is at each knot at its arrival time, with the velocity q_s(s_k) ds/dt there
    np.testing.assert_allclose(retiming.motion(times), path.knot_values(0), atol=1e-9)
    np.testing.assert_allclose(states[0], path.knot_values(0), atol=0)
    s, sd = retiming.gridpoints, retiming.path_velocities  # ds/dt at the knots: constant d2s/dt2 between grid points
    i = np.clip(s.searchsorted(path.breaks, side="right") - 1, 0, s.size - 2)
    u = (sd[i + 1] ** 2 - sd[i] ** 2) / (2 * (s[i + 1] - s[i]))
    speed = np.sqrt(sd[i] ** 2 + 2 * u * (path.breaks - s[i]))
    np.testing.assert_allclose(states[1], path.knot_values(1) * speed[:, None], atol=1e-9)


@pytest.mark.parametrize("seed, knots", [(21, 3), (22, 5)])
def test_the_free_answer_is_at_or_below_the_toppra_start_answer(seed, knots):
    """The free-knot NLP from TOPP-RA's timing (its knot arrival times and velocities) finds the same optimum as from
    the family's answer, which optimized_durations returns: never above the TOPP-RA start's verified answer."""
    from planner.min_time.optimized_durations import peer_starts

    body = random_spline(seed, 2, knots)
    context = _context(body)
    conditions = nlp.record_conditions(context.request)
    starts = dict(peer_starts(context, conditions, ("toppra", "ruckig")))
    start = starts["TOPP-RA's timing"]
    assert start.segment_count == knots - 1 and start.breaks[-1] < context.baseline.breaks[-1]
    outcome = nlp.optimize(
        context.request,
        context.normalization,
        start,
        time.perf_counter() + 60,
        2000,
        free_knot_states=True,
        conditions=conditions,
        incumbent_s=context.baseline.duration,
    )
    assert outcome.durations is not None
    verified = outcome.trajectory
    assert context.normalization.limit_ratio(context.normalization.motion(verified)) <= 1 + 1e-9
    entry = run({**body, "optimized_durations": {"free_knot_states": True, "max_wall_time_s": 15.0}})["optimized_durations"]
    assert entry["continuity"] == "C1"
    assert entry["duration"] <= outcome.durations.sum() * (1 + 1e-6)


def test_jerk_limited_free_knot_states_also_start_from_ruckigs_timing():
    """With a jerk limit the free NLP can start from Ruckig per segment's timing (its segment durations, its target
    knot states; run when the family's own NLP does not finish): Ruckig's own duration, through the knots, and the
    NLP from it returns a verified answer shorter than the uniformly scaled plan it has to beat."""
    from planner.min_time.optimized_durations import peer_starts, ruckig_durations

    body = jerk_limited(random_spline(24, 2, 5, "via_points", degree=5))
    context = _context(body)
    conditions = nlp.record_conditions(context.request)
    ((label, start),) = peer_starts(context, conditions)
    assert label == "Ruckig per segment's timing"
    ruckig = min_time({**body, "methods": ["uniform_scaling", "ruckig"]})["methods"]["ruckig"]
    assert ruckig["status"] == "ok"
    assert start.duration == pytest.approx(ruckig["duration"], rel=1e-9)
    np.testing.assert_allclose(ruckig_durations(context), ruckig["segment_durations"], rtol=1e-9)
    np.testing.assert_allclose(start(start.breaks), np.asarray(body["positions"]), atol=1e-9)  # through the knots
    outcome = nlp.optimize(
        context.request,
        context.normalization,
        start,
        time.perf_counter() + 60,
        2000,
        free_knot_states=True,
        conditions=conditions,
        incumbent_s=context.baseline.duration,
    )
    assert outcome.durations is not None and outcome.durations.sum() < context.baseline.duration
    answer = context.normalization.motion(outcome.trajectory)
    assert context.normalization.limit_ratio(answer) <= 1 + 1e-9
    np.testing.assert_allclose(outcome.trajectory(outcome.trajectory.breaks), np.asarray(body["positions"]), atol=1e-9)
    c, h, k = answer.coefficients, answer.intervals, np.arange(answer.coefficients.shape[2])
    for r, falling in ((1, k), (2, k * (k - 1))):  # a C2 quintic: velocity and acceleration continuous at the knots
        left = (c[:-1] * falling).sum(axis=2) / h[:-1, None] ** r
        right = c[1:, :, r] * r / h[1:, None] ** r
        np.testing.assert_allclose(left, right, rtol=1e-7, atol=1e-7)
