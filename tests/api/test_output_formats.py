"""POST /v1/plan output options over HTTP: exact ends in the served JSON, ROS 2 points, CSV, whole periods."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from pydantic import TypeAdapter

import planner
from api.responses import accepted_format, requested_format
from planner.contract import exact_ends
from planner.formats import FORMATS, PROFILE_FORMATS
from planner.min_time import min_time
from planner.min_time.schema import PLAN_ONLY_FIELDS, MinTimeRequest
from planner.plan import solve
from tests.planner.test_controller_output import RNG_SEEDS, bits, family_bodies, given_values

QUANTITIES = ("position", "velocity", "acceleration")
FAMILY_CASES = [(seed, name) for seed in RNG_SEEDS[:3] for name in family_bodies(0)]


def post_json(client, body, **kwargs):
    response = client.post("/v1/plan", json=body, **kwargs)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/json"
    return json.loads(response.content)  # the served text, parsed by the standard library


def post_csv(client, body, **kwargs) -> tuple[list[str], np.ndarray]:
    response = client.post("/v1/plan", json=body, **kwargs)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "text/csv; charset=utf-8"
    rows = list(csv.reader(io.StringIO(response.text, newline="")))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


@pytest.mark.parametrize(("seed", "name"), FAMILY_CASES)
def test_served_boundary_values_are_bit_exact_for_every_family(client, seed, name):
    body = {**family_bodies(seed)[name], "samples": 7}
    answer = post_json(client, body)
    for (end, order), value in given_values(body).items():
        index = 0 if end == "start" else -1
        assert bits(answer["samples"][QUANTITIES[order]][index]) == bits(value), (end, QUANTITIES[order])
        assert bits(answer["knots"][QUANTITIES[order]][index]) == bits(value), (end, QUANTITIES[order])
    if "positions" in body:
        assert bits(answer["knots"]["position"]) == bits(body["positions"])
    points = post_json(client, {**body, "profile_format": "ros2"})["samples"]["points"]
    for (end, order), value in given_values(body).items():
        point = points[0 if end == "start" else -1]
        assert bits(point[("positions", "velocities", "accelerations")[order]]) == bits(value)


@pytest.mark.parametrize(("seed", "name"), FAMILY_CASES)
@pytest.mark.parametrize("how", ["query", "accept"])
def test_csv_is_the_json_samples_bit_for_bit(client, seed, name, how):
    body = {**family_bodies(seed)[name], "sample_period": 0.05}
    samples = post_json(client, body)["samples"]
    kwargs = {"params": {"format": "csv"}} if how == "query" else {"headers": {"accept": "text/csv"}}
    header, table = post_csv(client, body, **kwargs)
    dof = len(samples["position"][0])
    assert header == ["time [s]"] + [f"joint_{j} {q}" for j in range(dof) for q in QUANTITIES]
    assert bits(table[:, 0]) == bits(samples["time"])
    for k, quantity in enumerate(QUANTITIES):
        assert bits(table[:, 1 + k :: 3]) == bits(samples[quantity])


def test_csv_names_the_joints_of_the_body(client):
    body = {**family_bodies(1)["quintic"], "samples": 3, "joint_names": ["shoulder", "elbow"]}
    header, table = post_csv(client, body, params={"format": "csv"})
    assert header == ["time [s]", *(f"{j} {q}" for j in ("shoulder", "elbow") for q in QUANTITIES)]
    assert table.shape == (3, 7)


def test_csv_of_a_plan_run_in_a_solver_worker(client):
    """enforce_limits plans run in the worker pool, which answers JSON bytes: the CSV is built from them."""
    body = {
        "method": "via_points",
        "times": [0, 1, 2.5, 4],
        "positions": [0, 50, -20, 30],
        "limits": {"velocity": 80, "acceleration": 300},
        "enforce_limits": True,
        "samples": 41,
    }
    samples = post_json(client, body)["samples"]
    header, table = post_csv(client, body, headers={"accept": "text/csv;q=0.9, application/json;q=0.5"})
    assert bits(table[:, 0]) == bits(samples["time"])
    assert bits(table[:, 1::3]) == bits(samples["position"])
    assert table[0, 1] == 0.0 and table[-1, 1] == 30.0


@pytest.mark.parametrize(
    "accept", ["application/json", "application/json, text/csv", "*/*", "text/csv;q=0", "text/html, */*;q=0.8", "text/csv;q=0.5, */*"]
)
def test_accept_headers_that_prefer_json_get_json(client, accept):
    post_json(client, {**family_bodies(0)["quintic"], "samples": 3}, headers={"accept": accept})


def test_format_json_overrides_an_accept_of_csv(client):
    post_json(client, {**family_bodies(0)["quintic"], "samples": 3}, params={"format": "json"}, headers={"accept": "text/csv"})


@pytest.mark.parametrize("profile_format", ["ros", "ros2"])
def test_csv_with_a_ros_profile_format_is_refused_naming_the_field(client, profile_format):
    response = client.post("/v1/plan", json={**family_bodies(0)["quintic"], "profile_format": profile_format}, params={"format": "csv"})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert "profile_format" in detail["loc"] and "CSV" in detail["msg"]


def test_duration_rounding_without_a_sample_period_is_a_422_saying_to_give_one(client):
    response = client.post("/v1/plan", json={**family_bodies(0)["quintic"], "duration_rounding": "up_to_period"})
    assert response.status_code == 422
    assert "give sample_period" in response.json()["detail"][0]["msg"]


def test_ros2_on_whole_periods_over_http(client):
    body = {**family_bodies(2)["cubic_spline_natural"], "sample_period": 0.001, "duration_rounding": "up_to_period", "profile_format": "ros2"}
    answer = post_json(client, body)
    points = answer["samples"]["points"]
    rounding = answer["duration_rounding"]
    assert len(points) == rounding["periods"] + 1
    nanoseconds = [p["time_from_start"]["sec"] * 1_000_000_000 + p["time_from_start"]["nanosec"] for p in points]
    assert nanoseconds == [1_000_000 * k for k in range(len(points))]  # every step exactly 1 ms
    assert all(0 <= p["time_from_start"]["nanosec"] < 1_000_000_000 for p in points)
    assert bits(points[-1]["positions"]) == bits(body["positions"][-1])
    assert bits(points[0]["accelerations"] + points[-1]["accelerations"]) == bits([0.0] * 4)


def test_the_csv_answer_is_documented_in_openapi(client):
    content = client.get("/openapi.json").json()["paths"]["/v1/plan"]["post"]["responses"]["200"]["content"]
    assert "text/csv; charset=utf-8" in content
    header = content["text/csv; charset=utf-8"]["example"].splitlines()[0]
    assert header == "time [s],shoulder position,shoulder velocity,shoulder acceleration,elbow position,elbow velocity,elbow acceleration"


@pytest.mark.parametrize("method", ["trapezoidal", "double_s"])
def test_served_profile_families_end_bit_exact(client, method):
    """The point-to-point profile families (when registered): exact ends over HTTP, CSV the same numbers."""
    if method not in planner.FAMILIES:
        pytest.skip(f"{method} is not registered")
    start, goal = [0.1234567, -0.7654321], [1.3333333, 0.4444444]
    body = {
        "method": method,
        "positions": [start, goal],
        "end_velocity": [0.0123, 0.0],
        "limits": {"velocity": 1.1, "acceleration": 2.3, "jerk": 9.1},
        "sample_period": 0.004,
        "duration_rounding": "up_to_period",
    }
    answer = post_json(client, body)
    samples, knots = answer["samples"], answer["knots"]
    factor = answer["duration_rounding"]["factor"]
    assert bits(samples["position"][0] + samples["position"][-1]) == bits(start + goal)
    assert bits(knots["position"][0] + knots["position"][-1]) == bits(start + goal)
    assert bits(samples["velocity"][0]) == bits([0.0, 0.0])
    assert bits(samples["velocity"][-1]) == bits(np.array([0.0123, 0.0]) * (1.0 / factor))
    _, table = post_csv(client, body, params={"format": "csv"})
    assert bits(table[:, 1::3]) == bits(samples["position"])


def test_every_registered_family_is_covered_by_the_exact_end_tests():
    covered = {body["method"] for body in family_bodies(0).values()} | {"trapezoidal", "double_s"}
    assert set(planner.FAMILIES) <= covered, f"add a body for {sorted(set(planner.FAMILIES) - covered)} to the exact-end tests"


# ---------- CSV on the other solver endpoints, and CSV-safe names ----------


def test_csv_header_neutralises_formula_names_over_http(client):
    body = {**family_bodies(1)["quintic"], "samples": 3, "joint_names": ["=cmd|' /C calc'!A0", "+SUM(1)"]}
    header, _ = post_csv(client, body, params={"format": "csv"})
    assert header[1::3] == ["'=cmd|' /C calc'!A0 position", "'+SUM(1) position"]


@pytest.mark.parametrize("names", [["a\tb", "c"], ["a", "a"], ["x\u2028", "y"]])
def test_unprintable_or_repeated_joint_names_are_a_422_naming_the_field(client, names):
    response = client.post("/v1/plan", json={**family_bodies(1)["quintic"], "joint_names": names}, params={"format": "csv"})
    assert response.status_code == 422
    detail = response.json()["detail"][0]
    assert detail["loc"][-1] == "joint_names" and "joint_names[" in detail["msg"]


@pytest.mark.parametrize("how", ["query", "accept"])
def test_task_plan_answers_its_joint_samples_as_csv(client, how):
    from api.routes.task_plan import TASK_PLAN_EXAMPLES

    body = {**TASK_PLAN_EXAMPLES["seed_002_rpr_line"]["value"], "samples": 5}
    answer = client.post("/v1/task-plan", json=body).json()
    kwargs = {"params": {"format": "csv"}} if how == "query" else {"headers": {"accept": "text/csv"}}
    response = client.post("/v1/task-plan", json=body, **kwargs)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "text/csv; charset=utf-8"
    rows = list(csv.reader(io.StringIO(response.text, newline="")))
    names = answer["robot"]["joint_names"]
    assert rows[0] == ["time [s]"] + [f"{j} {q}" for j in names for q in QUANTITIES]
    table = np.array([[float(x) for x in row] for row in rows[1:]])
    assert bits(table[:, 0]) == bits(answer["samples"]["time"])
    for k, quantity in enumerate(QUANTITIES):
        assert bits(table[:, 1 + k :: 3]) == bits(answer["samples"][quantity])
    assert client.post("/v1/task-plan", json=body, params={"format": "json"}, headers={"accept": "text/csv"}).json() == answer


@pytest.mark.parametrize(
    ("kwargs", "loc"), [({"params": {"format": "csv"}}, ["query", "format"]), ({"headers": {"accept": "text/csv"}}, ["header", "accept"])]
)
def test_min_time_refuses_csv_with_a_422_instead_of_json(client, kwargs, loc):
    body = {**family_bodies(1)["quintic"], "limits": {"velocity": 100, "acceleration": 1000}, "methods": ["uniform_scaling"]}
    response = client.post("/v1/min-time", json=body, **kwargs)
    assert response.status_code == 422 and response.headers["content-type"] == "application/json"
    detail = response.json()["detail"][0]
    assert detail["loc"] == loc and detail["type"] == "csv_not_available"
    assert "no CSV form" in detail["msg"] and "format=json" in detail["msg"] and "/v1/plan?format=csv" in detail["msg"]
    assert client.post("/v1/min-time", json=body, params={"format": "json"}, headers={"accept": "text/csv"}).status_code == 200


@pytest.mark.parametrize("method", ["double_s", "trapezoidal"])
def test_a_standstill_is_a_200_on_every_endpoint(client, method):
    body = {"method": method, "positions": [[0.5, 2.0], [0.5, 2.0]], "limits": {"velocity": 1, "acceleration": 2, "jerk": 5}}
    answer = post_json(client, body)
    assert answer["duration"] == 0.0 and answer["samples"]["time"] == [0.0]
    header, table = post_csv(client, body, params={"format": "csv"})
    assert table.tolist() == [[0.0, 0.5, 0.0, 0.0, 2.0, 0.0, 0.0]]
    assert client.post("/v1/plot", json=body).status_code == 200
    compared = client.post("/v1/min-time", json=body)
    assert compared.status_code == 200 and compared.json()["fastest"] is None


# ---------- the registries: FORMATS (the answer's media type), PROFILE_FORMATS (the samples' layout) ----------

SEED_BODY = {**family_bodies(2)["cubic_spline_clamped"], "samples": 5, "joint_names": ["base", "arm"]}


def without_solve_time(answer: dict) -> dict:
    return {**answer, "solver": {k: v for k, v in answer["solver"].items() if k != "solve_time_s"}}


@pytest.mark.parametrize("name", list(FORMATS))
def test_every_format_is_answered_in_its_media_type_by_its_encoder(client, name):
    """?format=<name> for each registered format: its media type, and the body its encoder writes from planner.plan's answer."""
    output = FORMATS[name]
    response = client.post("/v1/plan", json=SEED_BODY, params={"format": name})
    assert response.status_code == 200 and response.headers["content-type"] == output.media_type
    local = planner.plan(SEED_BODY)
    expected = output.encode(local, SEED_BODY["joint_names"])
    if output.samples_only:  # the samples alone: the same text, character for character
        assert response.text == expected
    else:  # the whole response: the same JSON, the solve's wall time aside
        assert without_solve_time(json.loads(response.content)) == without_solve_time(json.loads(expected))


@pytest.mark.parametrize(
    ("accept", "expected"),
    [
        (None, "json"),
        ("text/csv", "csv"),
        ("application/json, text/csv", "json"),
        ("text/csv, application/json", "csv"),
        ("text/csv;q=0.5, application/json", "json"),
        ("*/*;q=0.1, text/csv;q=0.2", "csv"),
        ("text/csv;q=0", "json"),
        ("text/html, */*;q=0.8", "json"),
    ],
)
def test_accept_negotiation_picks_the_registered_format(accept, expected):
    assert accepted_format(accept) == expected
    assert requested_format("json", accept) == "json" and requested_format("csv", accept) == "csv"  # ?format= decides


@pytest.mark.parametrize("profile_format", list(PROFILE_FORMATS))
def test_every_profile_format_lays_out_the_samples_by_its_encoder(profile_format):
    """The served samples are the layout's encoder applied to the plan's sampled motion (its first and last samples exact)."""
    body = {**SEED_BODY, "profile_format": profile_format}
    plan = solve(body)
    times = plan.sample_times()
    sampled = plan.trajectory.sample(times, 4)
    exact_ends(sampled, plan.knot_states, plan.exact_knot_states)
    layout = PROFILE_FORMATS[profile_format]
    assert planner.plan(body)["samples"] == layout.encode(times, sampled, plan.trajectory.start_time, ["base", "arm"], True)
    assert layout.columns == (profile_format == "columns")


# ---------- min-time: the output options it uses, and the plan-only ones it refuses ----------

MIN_TIME_BODY = {**family_bodies(1)["cubic_spline_natural"], "limits": {"velocity": 100, "acceleration": 1000}, "methods": ["uniform_scaling"]}
PLAN_ONLY_VALUES = {"duration_rounding": "up_to_period", "basis": "absolute", "profile_format": "ros2"}


@pytest.mark.parametrize("field", PLAN_ONLY_FIELDS)
def test_min_time_refuses_a_plan_only_output_field_naming_it_and_the_plan_endpoint(client, field):
    body = {**MIN_TIME_BODY, field: PLAN_ONLY_VALUES[field]}
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 422
    (detail,) = response.json()["detail"]
    assert detail["loc"] == ["body", "cubic_spline", field] and detail["type"] == "plan_only"
    assert detail["msg"].startswith(f"{field} shapes a plan's response: it applies to POST /v1/plan")
    with pytest.raises(planner.InvalidProblem) as caught:  # the library says the same
        min_time(body)
    assert caught.value.errors[0]["msg"] == detail["msg"]


def test_min_time_takes_the_output_fields_it_uses():
    """samples (with include_samples) set the instants; joint_names are accepted (they name the joints of its figure)."""
    answer = min_time({**MIN_TIME_BODY, "include_samples": True, "samples": 7, "joint_names": ["a", "b"]})
    samples = answer["methods"]["uniform_scaling"]["samples"]
    assert len(samples["time"]) == 7 and samples["time"][0] == MIN_TIME_BODY["times"][0]
    schema = TypeAdapter(MinTimeRequest).json_schema()
    for model in schema["$defs"].values():
        if "method" in model.get("properties", {}):
            assert {"samples", "sample_period", "joint_names"} <= set(model["properties"]) and not set(PLAN_ONLY_FIELDS) & set(model["properties"])
