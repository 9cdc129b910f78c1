"""Joint position limits in every family (issue 14): exact extremes from the roots of the velocity, violations
in limits_check, not fixable by uniform time scaling, bounds as inequalities of the via-points QP, bad input
named; and a body's ``robot`` whose limits apply where the body gives none.

References are independent of the planner's root finder: the seed's closed form, scipy ``PPoly`` roots of
the derivative built from the response's own coefficients, and dense sampling."""

import pickle

import numpy as np
import pytest
from scipy.interpolate import PPoly

import planner
from planner.min_time import min_time
from planner.plan import parse_problem

DENSE = 200_001
FREE = {"start_velocity": None, "end_velocity": None, "start_acceleration": None, "end_acceleration": None}
DEGENERATE = {"method": "four_three_four", "times": [0, 2, 4, 6], "positions": [0, 0, 90, 90]}  # seed 000, eq. (29)


def reference_extremes(response: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(min, min_time, max, max_time) per joint from the response's local-basis coefficients, by scipy:
    the segment ends and PPoly.derivative().roots() of each joint."""
    assert response["basis"] == "local"
    breaks = np.array(response["breaks"])
    n = max(s["degree"] for s in response["segments"]) + 1
    out = []
    for j in range(response["dof"]):
        c = np.zeros((n, len(response["segments"])))
        for i, segment in enumerate(response["segments"]):
            ascending = segment["coefficients"][j]
            c[n - len(ascending) :, i] = ascending[::-1]
        pp = PPoly(c, breaks, extrapolate=False)
        roots = pp.derivative().roots(discontinuity=False, extrapolate=False)
        candidates = np.concatenate([breaks, roots[np.isfinite(roots)]])
        values = pp(candidates)  # a position is continuous: either side of a break gives it
        low, high = int(np.argmin(values)), int(np.argmax(values))
        out.append((values[low], candidates[low], values[high], candidates[high]))
    return tuple(np.array(column) for column in zip(*out))


def dense_range(trajectory) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(trajectory.start_time, trajectory.end_time, DENSE)
    q = trajectory(t)
    return q.min(axis=0), q.max(axis=0)


# --- seed 000: the degenerate 4-3-4 undershoots q0 -------------------------------------------------------------


def test_seed_000_undershoot_below_a_floor_at_q0_is_reported_with_its_instant():
    """Eq. (29): q0 = q1 = 0, q2 = qf = 90 at t = 0, 2, 4, 6. The seed's lift-off quartic q_L = v1 h (tau^4 - tau^3)
    (v1 = 22.5 from the knots, h = 2) has q_L' = 0 at tau = 3/4, t = 1.5, where q = 45 (81 - 108) / 256. With a
    floor at q0 (and no ceiling to speak of) that is the one violation."""
    plan = planner.solve({**DEGENERATE, "limits": {"position": [0, 1000]}})
    v1 = plan.knots.velocity[1, 0]
    assert v1 == pytest.approx(22.5, abs=1e-12)
    closed_form = v1 * 2 * (0.75**4 - 0.75**3)
    assert closed_form == pytest.approx(-4.74609375, abs=1e-12)  # 45 (81 - 108) / 256
    response = planner.plan({**DEGENERATE, "limits": {"position": [0, 1000]}})
    low, low_time, _, _ = reference_extremes(response)
    sampled_low, _ = dense_range(plan.trajectory)
    check = plan.limits_check
    assert not check.satisfied and response["limits_check"]["satisfied"] is False
    [violation] = check.violations
    assert (violation.joint, violation.quantity, violation.limit) == (0, "position", 0.0)
    assert violation.peak == pytest.approx(closed_form, abs=1e-12) == pytest.approx(low[0], abs=1e-12)
    assert violation.time == pytest.approx(1.5, abs=1e-12) == pytest.approx(low_time[0], abs=1e-12)
    assert sampled_low[0] >= violation.peak - 1e-12 and sampled_low[0] == pytest.approx(violation.peak, abs=1e-8)
    [entry] = response["limits_check"]["violations"]
    assert entry == {"joint": 0, "quantity": "position", "peak": violation.peak, "limit": 0.0, "time": violation.time}
    extremes = response["position_extremes"][0]
    assert extremes["min"] == violation.peak and extremes["min_time"] == violation.time
    assert extremes["max"] == pytest.approx(90 + 4.74609375, abs=1e-12) and extremes["max_time"] == pytest.approx(4.5, abs=1e-12)


def test_a_floor_just_below_the_undershoot_is_met_and_the_tolerance_is_the_documented_one():
    minimum = -4.74609375
    for floor, satisfied in ((minimum - 1e-6, True), (minimum, True), (minimum * (1 - 1e-7), False)):
        check = planner.solve({**DEGENERATE, "limits": {"position": [floor, 95]}}).limits_check
        assert check.satisfied is satisfied, floor


def test_without_position_limits_the_existing_contract_is_unchanged():
    """No position bounds: limits_check and time_scaling are what they were (the velocity's), and there is no
    sources key without a robot."""
    response = planner.plan({**DEGENERATE, "limits": {"velocity": 30}})
    assert [v["quantity"] for v in response["limits_check"]["violations"]] == ["velocity"]
    assert set(response["limits_check"]) == {"satisfied", "violations"}
    assert "position_extremes" not in response
    assert response["time_scaling"]["notes"] == []
    assert planner.plan(DEGENERATE)["limits_check"] is None


# --- exact extremes vs scipy ----------------------------------------------------------------------------------


def random_bodies(rng: np.random.Generator, count: int):
    for index in range(count):
        knots = int(rng.integers(4, 9))
        dof = int(rng.integers(1, 4))
        times = np.cumsum(rng.uniform(0.2, 2.0, knots)).tolist()
        positions = rng.normal(0, 3, (knots, dof)).tolist()
        family = index % 4
        if family == 0:
            yield {"method": "cubic_spline", "times": times, "positions": positions}
        elif family == 1:
            yield {"method": "via_points", "degree": 5, "times": times, "positions": positions, **FREE}
        elif family == 2:
            yield {"method": "four_three_four", "times": times[:4], "positions": positions[:4]}
        else:
            start = {"position": positions[0], "velocity": rng.normal(0, 5, dof).tolist(), "acceleration": rng.normal(0, 9, dof).tolist()}
            goal = {"position": positions[1], "velocity": rng.normal(0, 5, dof).tolist()}
            yield {"method": "quintic", "times": times[:2], "start": start, "goal": goal}


def test_position_extremes_match_scipy_roots_of_the_derivative_on_random_motions():
    rng = np.random.default_rng(14)
    worst = 0.0
    for body in random_bodies(rng, 60):
        response = planner.plan(body)
        low, _, high, _ = reference_extremes(response)
        exact = planner.solve(body).position_range
        got = [
            {"min": a, "min_time": b, "max": c, "max_time": d}
            for a, b, c, d in zip(exact.minimum.tolist(), exact.minimum_time.tolist(), exact.maximum.tolist(), exact.maximum_time.tolist())
        ]
        bounded = planner.plan({**body, "limits": {"position": [-1e6, 1e6]}})  # the response carries the same numbers
        assert [{k: e[k] for k in ("min", "min_time", "max", "max_time")} for e in bounded["position_extremes"]] == got
        scale = max(1.0, float(np.abs(np.concatenate([low, high])).max()))
        for j, entry in enumerate(got):
            worst = max(worst, abs(entry["min"] - low[j]) / scale, abs(entry["max"] - high[j]) / scale)
            # instants: the same extreme (a flat extreme's instant may differ; its value then agrees anyway)
            assert response_position(response, j, entry["min_time"]) == pytest.approx(low[j], abs=1e-12 * scale)
            assert response_position(response, j, entry["max_time"]) == pytest.approx(high[j], abs=1e-12 * scale)
    assert worst <= 1e-12


def response_position(response: dict, joint: int, t: float) -> float:
    """q_joint(t) from the response's local coefficients (Horner)."""
    for segment in response["segments"]:
        if segment["start_time"] <= t <= segment["end_time"]:
            x = t - segment["start_time"]
            return float(np.polynomial.polynomial.polyval(x, segment["coefficients"][joint]))
    raise AssertionError(f"t={t} outside the motion")


def test_random_bounds_give_exactly_the_violations_scipy_predicts():
    rng = np.random.default_rng(7)
    seen = set()
    for body in random_bodies(rng, 24):
        response = planner.plan(body)
        low, _, high, _ = reference_extremes(response)
        dof = response["dof"]
        lower = low + rng.uniform(-0.5, 0.5, dof)
        upper = np.maximum(high + rng.uniform(-0.5, 0.5, dof), lower + 0.1)
        bounded = planner.plan({**body, "limits": {"position": np.column_stack([lower, upper]).tolist()}})
        expected = sorted([(j, "min") for j in range(dof) if low[j] < lower[j]] + [(j, "max") for j in range(dof) if high[j] > upper[j]])
        got = sorted((v["joint"], "min" if v["peak"] < v["limit"] else "max") for v in bounded["limits_check"]["violations"])
        assert got == expected
        seen.add(bool(expected))
        assert bounded["limits_check"]["satisfied"] is (not expected)
        for v in bounded["limits_check"]["violations"]:
            assert v["quantity"] == "position"
            assert v["limit"] == (lower if v["peak"] < v["limit"] else upper)[v["joint"]]
    assert seen == {True, False}  # bodies with and without violations


# --- uniform time scaling cannot fix a position ------------------------------------------------------------------


def test_time_scaling_reports_and_applies_but_the_position_violation_stays():
    body = {**DEGENERATE, "limits": {"position": [0, 90], "velocity": 30}}
    reported = planner.solve(body)
    assert reported.time_scaling.factor == pytest.approx(56.25 / 30, rel=1e-12)  # the middle cubic's peak, 56.25 at t = 3
    notes = [n for n in reported.time_scaling.notes if "position" in n]
    assert len(notes) == 2 and all("does not change positions" in n for n in notes)
    applied = planner.solve({**body, "time_scaling": "apply"})
    assert applied.time_scaling.applied
    assert not applied.limits_check.satisfied
    assert [v.quantity for v in applied.limits_check.violations] == ["position", "position"]  # the velocity is met now
    low, _, high, _ = reference_extremes(planner.plan({**body, "time_scaling": "apply"}))
    assert applied.position_range.minimum[0] == pytest.approx(low[0], abs=1e-12) == pytest.approx(-4.74609375, abs=1e-12)
    assert applied.position_range.minimum_time[0] == pytest.approx(1.5 * 56.25 / 30, abs=1e-12)
    assert high[0] == pytest.approx(94.74609375, abs=1e-12)


def test_time_scaling_needs_more_than_position_bounds():
    with pytest.raises(planner.InvalidProblem, match="uniform scaling leaves positions unchanged"):
        planner.solve({**DEGENERATE, "limits": {"position": [0, 90]}, "time_scaling": "report"})
    assert planner.solve({**DEGENERATE, "limits": {"position": [0, 90]}}).time_scaling is None


def test_min_time_does_not_call_a_position_violating_uniform_answer_ok():
    outside = min_time({**DEGENERATE, "limits": {"position": [0, 90], "velocity": 30, "acceleration": 100}, "methods": ["uniform_scaling"]})
    entry = outside["methods"]["uniform_scaling"]
    assert entry["status"] == "failed" and "does not change positions" in entry["message"] and "-4.74609375" in entry["message"]
    assert outside["fastest"] is None
    inside = min_time({**DEGENERATE, "limits": {"position": [-5, 95], "velocity": 30, "acceleration": 100}, "methods": ["uniform_scaling"]})
    assert inside["methods"]["uniform_scaling"]["status"] == "ok"
    assert inside["methods"]["uniform_scaling"]["duration"] == pytest.approx(6 * 56.25 / 30, rel=1e-12)


# --- the via-points QP with position bounds --------------------------------------------------------------------

QP_BODY = {"method": "via_points", "degree": 5, "times": [0, 1, 2, 3.5], "positions": [[0, 10], [40, -5], [30, 20], [90, 0]], **FREE}


@pytest.mark.parametrize("backend", ["qpoases", "osqp"])
def test_the_qp_keeps_positions_within_bounds_the_unconstrained_answer_leaves(backend):
    free = planner.solve(QP_BODY)
    low, high = dense_range(free.trajectory)
    bounds = [[0.0, 90.0], [-5.0, 20.0]]  # joint 0: knots on both bounds (0 at the start, 90 at the goal)
    assert low[1] < -5.0 - 1 and high[1] > 20 + 1  # -6.84 and 26.84
    fitted = planner.solve({**QP_BODY, "enforce_limits": True, "qp_solver": backend, "limits": {"position": bounds}})
    low, high = dense_range(fitted.trajectory)
    lower, upper = np.array(bounds).T
    assert (low >= lower - 1e-9).all() and (high <= upper + 1e-9).all()
    assert fitted.limits_check.satisfied
    assert np.allclose(fitted.trajectory(np.array(QP_BODY["times"])), QP_BODY["positions"], atol=1e-9)  # still through the knots
    assert fitted.solver["backend"].endswith("qpoases" if backend == "qpoases" else "osqp")


def test_the_qp_meets_position_and_velocity_bounds_together():
    limits = {"position": [[0.0, 90.0], [-5.0, 20.0]], "velocity": [70, 40]}
    fitted = planner.solve({**QP_BODY, "enforce_limits": True, "limits": limits})
    low, high = dense_range(fitted.trajectory)
    assert (low >= np.array([0.0, -5.0]) - 1e-9).all() and (high <= np.array([90.0, 20.0]) + 1e-9).all()
    t = np.linspace(0, 3.5, DENSE)
    assert (np.abs(fitted.trajectory(t, 1)).max(axis=0) <= np.array([70, 40]) * (1 + 1e-9)).all()


def test_the_qp_is_infeasible_only_when_no_motion_fits():
    with pytest.raises(planner.InfeasibleProblem, match=r"knot 3 .* outside limits.position"):
        planner.solve({**QP_BODY, "enforce_limits": True, "limits": {"position": [-10, 80]}})
    no_freedom = {"method": "via_points", "degree": 5, "times": [0, 1, 2, 3], "positions": [0, 1, 0.2, 1], "enforce_limits": True}
    with pytest.raises(planner.InfeasibleProblem, match="leave no freedom"):  # its exact maximum is 1.0178 at t = 1.081
        planner.solve({**no_freedom, "limits": {"position": [0, 1]}})
    planner.solve({**no_freedom, "limits": {"position": [0, 1.02]}})  # the same motion, within these


@pytest.mark.parametrize("backend", ["qpoases", "osqp"])
def test_a_knot_on_a_bound_is_passed_with_zero_velocity_and_an_outward_given_velocity_is_infeasible(backend):
    """0, 1, 0.5 at t = 0, 1, 2 within [0, 1]: the cubic spline overshoots 1 after the middle knot, which is on the
    max, so a motion inside has q'(1) = 0; one exists, and the QP finds it. A given start velocity of -1 at q = 0
    leaves the min at once: infeasible, said so."""
    body = {"method": "via_points", "degree": 3, "times": [0, 1, 2], "positions": [0, 1, 0.5], "start_velocity": None, "end_velocity": None}
    _, free_high = dense_range(planner.solve(body).trajectory)
    assert free_high[0] > 1 + 1e-3
    body.update(enforce_limits=True, qp_solver=backend, limits={"position": [0, 1]})
    fitted = planner.solve(body)
    low, high = dense_range(fitted.trajectory)
    assert low[0] >= -1e-9 and high[0] <= 1 + 1e-9
    assert fitted.trajectory(1.0, nu=1)[0] == pytest.approx(0.0, abs=1e-7)
    with pytest.raises(planner.InfeasibleProblem, match="given start velocity there points out of limits.position"):
        planner.solve({**body, "start_velocity": -1, "limits": {"position": [0, 1.5]}})


def test_a_robot_bound_on_one_side_only_enters_the_qp():
    """rpr-planar: q2 >= 0 and nothing above (seed 002). The unconstrained fit dips below 0 between knots on 0."""
    body = {"method": "via_points", "degree": 5, "times": [0, 1, 2, 3], "positions": [[0, 1, 0], [0.5, 0, 1], [1, 0, 0.5], [0, 1, 1]], **FREE}
    free_low, _ = dense_range(planner.solve(body).trajectory)
    assert free_low[1] < -1e-3
    fitted = planner.solve({**body, "robot": "rpr-planar", "enforce_limits": True})
    assert fitted.problem.limit_sources == {"position": "robot"}
    low, _ = dense_range(fitted.trajectory)
    assert low[1] >= -1e-9
    assert fitted.limits_check.satisfied


def test_a_dh_robot_limiting_some_joints_only_enters_the_qp():
    """A DH robot with a position range on joint 0 only and a velocity limit on joint 1 only (the other joint's
    is infinite): the unconstrained cubic leaves both (0.9093 > 0.9 between knots, 0.7 > 0.68 at the start);
    the QP meets both by dense sampling."""
    joints = [{"type": "revolute", "a": 1, "position": [-0.6, 0.9]}, {"type": "prismatic", "velocity": 0.68}]
    body = {"method": "via_points", "times": [0, 1, 2], "positions": [[0, 0], [0.9, 0.5], [-0.5, 0.2]], "start_velocity": None, "end_velocity": None}
    body["robot"] = {"dh": {"convention": "standard", "joints": joints}}
    free = planner.solve(body)
    assert {(v.joint, v.quantity) for v in free.limits_check.violations} == {(0, "position"), (1, "velocity")}
    assert free.problem.limit_sources == {"velocity": "robot", "position": "robot"}
    fitted = planner.solve({**body, "enforce_limits": True})
    t = np.linspace(0, 2, DENSE)
    low, high = dense_range(fitted.trajectory)
    assert low[0] >= -0.6 - 1e-9 and high[0] <= 0.9 + 1e-9
    assert np.abs(fitted.trajectory(t, 1)[:, 1]).max() <= 0.68 * (1 + 1e-9)
    assert fitted.limits_check.satisfied


# --- the robot field -------------------------------------------------------------------------------------------

PANDA = {"method": "via_points", "times": [0, 1], "positions": [[0, 0.5, 0, -1.5, 0, 1.5, 0], [0.5, 0.2, 0.3, -1.0, 0.2, 2.0, 0.4]]}


def test_a_robots_limits_apply_where_the_body_gives_none():
    plan = planner.solve({**PANDA, "robot": "panda"})
    robot = plan.robot
    assert robot.dof == 7
    assert plan.problem.limit_sources == {"velocity": "robot", "acceleration": "robot", "jerk": "robot", "position": "robot"}
    assert np.array_equal(plan.problem.limit_arrays["velocity"], robot.velocity_limits)
    assert np.array_equal(plan.problem.position_bounds, robot.position_limits.T)
    peaks = plan.peaks
    expected = max(
        float(np.max(np.abs(peaks[q][0]) / getattr(robot, f"{q}_limits"))) ** (1 / r) for r, q in enumerate(("velocity", "acceleration", "jerk"), 1)
    )
    assert plan.time_scaling.factor == pytest.approx(expected, rel=1e-12)
    response = planner.plan({**PANDA, "robot": {"name": "panda"}, "limits": {"velocity": 0.5}})  # the body's velocity overrides the robot's
    assert response["limits_check"]["sources"] == {"velocity": "body", "acceleration": "robot", "jerk": "robot", "position": "robot"}
    slow = {v["joint"]: v["limit"] for v in response["limits_check"]["violations"] if v["quantity"] == "velocity"}
    peak = np.abs(plan.peaks["velocity"][0])
    assert slow == {j: 0.5 for j in np.flatnonzero(peak > 0.5)} and slow


def test_a_robot_position_bound_is_checked_like_the_bodys():
    """Seed 000's 4-3-4 undershoot on rpr-planar's prismatic joint (q2 >= 0): a violation sourced from the robot."""
    body = {"method": "four_three_four", "times": [0, 2, 4, 6], "positions": [[0, 0, 0], [0, 0, 0], [1, 0.9, 1], [1, 0.9, 1]], "robot": "rpr-planar"}
    response = planner.plan(body)
    low, low_time, _, _ = reference_extremes(response)
    [violation] = response["limits_check"]["violations"]
    assert (violation["joint"], violation["quantity"], violation["limit"]) == (1, "position", 0.0)
    assert violation["peak"] == pytest.approx(low[1], abs=1e-12) == pytest.approx(0.9 * -4.74609375 / 90, abs=1e-12)
    assert violation["time"] == pytest.approx(low_time[1], abs=1e-12)
    assert response["limits_check"]["sources"] == {"position": "robot"}


def test_a_parsed_problem_with_a_robot_pickles_and_dh_robots_work():
    problem = parse_problem({**PANDA, "robot": "panda"})
    copy = pickle.loads(pickle.dumps(problem))
    assert copy.robot == "panda" and copy.limit_sources == problem.limit_sources
    assert planner.solve(copy).robot.model is planner.solve(problem).robot.model  # cached by catalogue name (each with its own workspace)
    dh = {"dh": {"convention": "standard", "joints": [{"type": "revolute", "a": 1, "position": [-1, 1]}, {"type": "prismatic", "velocity": 1}]}}
    plan = planner.solve({"method": "via_points", "times": [0, 1], "positions": [[0, 0], [1.5, 1]], "robot": dh})
    assert plan.robot.dof == 2
    assert {(v.joint, v.quantity) for v in plan.limits_check.violations} == {(0, "position"), (1, "velocity")}
    assert pickle.loads(pickle.dumps(plan.problem)).robot == plan.problem.robot


# --- bad input over HTTP ---------------------------------------------------------------------------------------


# ``client``: the session's in-process client of the real app (tests/conftest.py)


TWO_JOINTS = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [[0, 0], [1, 1], [0, 2]]}


def detail_text(response) -> str:
    return " ".join(".".join(map(str, e["loc"])) + " " + e["msg"] for e in response.json()["detail"])


@pytest.mark.parametrize(
    "position, words",
    [
        ([1, 0], "min must be below max"),
        ([[0, 1], [2, 2]], "limits.position[1]"),
        ([[0, 1]], "1 [min, max] pairs but the problem has 2 joints"),
        ([[0, 1], [0, 1], [0, 1]], "3 [min, max] pairs"),
        ([[0, 1, 2], [0, 1]], "at most 2 items"),
        ([[[0, 1]], [0, 1]], "valid number"),
        ([0, 1, 2], "at most 2 items"),
        ([0, "1"], "valid number"),
    ],
)
def test_bad_position_limits_are_422_naming_limits_position(client, position, words):
    response = client.post("/v1/plan", json={**TWO_JOINTS, "limits": {"position": position}})
    assert response.status_code == 422
    text = detail_text(response)
    assert "limits.position" in text or "limits" in text and "position" in text
    assert words in text


def test_a_robot_with_another_joint_count_or_unknown_is_422_naming_robot(client):
    response = client.post("/v1/plan", json={**TWO_JOINTS, "robot": "panda"})
    assert response.status_code == 422 and "robot 'panda' has 7 joints but the problem has 2" in detail_text(response)
    response = client.post("/v1/plan", json={**TWO_JOINTS, "robot": "no-such-robot"})
    assert response.status_code == 422 and "robot" in response.json()["detail"][0]["loc"] and "not in the catalogue" in detail_text(response)
    response = client.post("/v1/plan", json={**TWO_JOINTS, "robot": 5})
    assert response.status_code == 422 and "robot" in response.json()["detail"][0]["loc"]
    ok = client.post("/v1/plan", json={**TWO_JOINTS, "robot": "pr-planar", "limits": {"position": [[-1, 1.5], [0, 3]]}})
    assert ok.status_code == 200 and ok.json()["limits_check"]["sources"] == {"position": "body"}
