"""Error mapping: every validation rule's 422 with its message, NaN literals, 413, planner errors, 500."""
from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

import planner
from api.app import create_app
from api.errors import json_safe
from api.schemas import SEED_SPLINE, SEED_VIA_POINTS
from api.settings import Settings

SPLINE = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0]}


def post_raw(client, raw: str | bytes):
    return client.post("/v1/plan", content=raw, headers={"content-type": "application/json"})


def single_error(response, status=422) -> dict:
    assert response.status_code == status, response.text
    detail = response.json()["detail"]
    assert isinstance(detail, list) and len(detail) == 1, detail
    assert "Traceback" not in response.text
    return detail[0]


# --- NaN / Infinity literals: FastAPI's parser accepts them, its default handler would answer 500 ---

@pytest.mark.parametrize("literal, echoed", [("NaN", "NaN"), ("Infinity", "Infinity"), ("-Infinity", "-Infinity")])
def test_non_finite_literal_in_a_number_field(client, literal, echoed):
    raw = f'{{"method": "cubic_spline", "times": [0, {literal}, 2], "positions": [0, 1, 0]}}'
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body", "cubic_spline", "times", 1]
    assert error["msg"] == "Input should be a finite number"
    assert error["type"] == "finite_number"
    assert error["input"] == echoed


def test_non_finite_literal_in_a_limit(client):
    raw = '{"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "limits": {"velocity": NaN}}'
    response = post_raw(client, raw)
    assert response.status_code == 422
    messages = {(tuple(e["loc"]), e["msg"]) for e in response.json()["detail"]}
    assert (("body", "cubic_spline", "limits", "velocity", "number"), "Input should be a finite number") in messages


def test_non_finite_literal_in_an_unknown_field(client):
    raw = '{"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "speed": Infinity}'
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body", "cubic_spline", "speed"]
    assert error["msg"] == "Extra inputs are not permitted"
    assert error["input"] == "Infinity"


def test_non_finite_literal_in_a_string_field(client):
    raw = '{"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "joint_names": [NaN]}'
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body", "cubic_spline", "joint_names", 0]
    assert error["msg"] == "Input should be a valid string"
    assert error["input"] == "NaN"


# --- malformed bodies ---

def test_broken_json(client):
    error = single_error(post_raw(client, '{"method": "cubic_spline", "times": [0, 1'))
    assert error["type"] == "json_invalid"
    assert error["msg"] == "JSON decode error"


def test_empty_body(client):
    error = single_error(post_raw(client, ""))
    assert (error["loc"], error["msg"], error["type"]) == (["body"], "Field required", "missing")


@pytest.mark.parametrize("raw", ["[1, 2]", "3", '"cubic_spline"', "null"])
def test_non_object_body(client, raw):
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body"]
    assert error["msg"] == "Input should be a valid dictionary or object to extract fields from"


def test_unknown_method(client):
    error = single_error(client.post("/v1/plan", json={"method": "bezier"}))
    assert error["type"] == "union_tag_invalid"
    assert error["msg"] == (
        "Input tag 'bezier' found using 'method' does not match any of the expected tags: "
        "'four_three_four', 'cubic_spline', 'quintic', 'via_points'"
    )


def test_missing_method(client):
    error = single_error(client.post("/v1/plan", json={"times": [0, 1], "positions": [0, 1]}))
    assert error["type"] == "union_tag_not_found"
    assert "'method'" in error["msg"]


# --- the schema's rules, each with its message ---

RULES = [
    pytest.param({**SPLINE, "times": [0, 2, 2]}, ["body", "cubic_spline"],
                 "times must be strictly increasing: times[2]=2.0 <= times[1]=2.0", id="times_order"),
    pytest.param({**SPLINE, "positions": [0, 1]}, ["body", "cubic_spline"],
                 "positions has 2 entries but times has 3; give one position per time", id="positions_count"),
    pytest.param({**SPLINE, "positions": [[0, 1], [1, 2], [0]]}, ["body", "cubic_spline"],
                 "positions[2] has 1 joint values but positions[0] has 2; every entry needs one value per joint", id="joint_count"),
    pytest.param({**SPLINE, "positions": [0, [1, 2], 0]}, ["body", "cubic_spline"],
                 "positions: entries mix numbers and lists (positions[0] and positions[1]); use lists of one value per joint everywhere",
                 id="mixed_joint_values"),
    pytest.param({**SPLINE, "limits": {"velocity": [1, 2]}}, ["body", "cubic_spline"],
                 "limits.velocity has 2 joint values but the problem has 1 joints", id="limit_joint_count"),
    pytest.param({**SPLINE, "time_scaling": "apply"}, ["body", "cubic_spline"],
                 "time_scaling 'apply' needs limits (velocity, acceleration or jerk)", id="scaling_needs_limits"),
    pytest.param({**SPLINE, "samples": 10, "sample_period": 0.1}, ["body", "cubic_spline"],
                 "give samples or sample_period, not both", id="samples_or_period"),
    pytest.param({**SPLINE, "joint_names": ["a", "b"]}, ["body", "cubic_spline"],
                 "joint_names has 2 names but the problem has 1 joints", id="joint_names_count"),
    pytest.param({**SPLINE, "boundary": "periodic", "positions": [0, 1, 0.5]}, ["body", "cubic_spline"],
                 "boundary 'periodic' needs the last position equal to the first: joint 0 has positions[0]=0.0 and positions[-1]=0.5",
                 id="periodic_ends"),
    pytest.param({**SPLINE, "boundary": "natural", "start_velocity": 1}, ["body", "cubic_spline"],
                 "start_velocity/end_velocity apply to boundary 'clamped' only, not 'natural'", id="clamped_only"),
    pytest.param({**SEED_VIA_POINTS, "enforce_limits": True}, ["body", "via_points"],
                 "enforce_limits needs limits (velocity, acceleration or jerk)", id="enforce_needs_limits"),
    pytest.param({**SEED_VIA_POINTS, "minimize": "snap"}, ["body", "via_points"],
                 "minimize 'snap' is identically zero for degree 3; use acceleration or jerk", id="snap_degree_3"),
    pytest.param({"method": "quintic", "times": [0, 1], "start": {"position": [0, 1]}, "goal": {"position": 1}}, ["body", "quintic"],
                 "goal.position has 1 joint values but start.position has 2; both need one value per joint", id="quintic_joints"),
    pytest.param({**SPLINE, "times": [0, True, 2]}, ["body", "cubic_spline", "times", 1],
                 "Input should be a valid number", id="boolean_is_not_a_number"),
    pytest.param({**SPLINE, "times": [0, "1", 2]}, ["body", "cubic_spline", "times", 1],
                 "Input should be a valid number", id="string_is_not_a_number"),
    pytest.param({**SPLINE, "times": [0, 1, 2e10]}, ["body", "cubic_spline", "times", 2],
                 "Input should be less than or equal to 1000000000", id="magnitude_cap"),
    pytest.param({**SPLINE, "samples": 1}, ["body", "cubic_spline", "samples"],
                 "Input should be greater than or equal to 2", id="samples_min"),
    pytest.param({**SPLINE, "samples": 2.5}, ["body", "cubic_spline", "samples"],
                 "Input should be a valid integer", id="samples_integer"),
    pytest.param({**SPLINE, "basis": "chebyshev"}, ["body", "cubic_spline", "basis"],
                 "Input should be 'local', 'normalized' or 'absolute'", id="basis_enum"),
    pytest.param({**SPLINE, "times": [0]}, ["body", "cubic_spline", "times"],
                 "List should have at least 2 items after validation, not 1", id="too_few_knots"),
    pytest.param({**SPLINE, "tension": 1}, ["body", "cubic_spline", "tension"], "Extra inputs are not permitted", id="extra_field"),
    pytest.param({"method": "four_three_four", "times": [0, 1, 2], "positions": [0, 1, 2, 3]}, ["body", "four_three_four", "times"],
                 "List should have at least 4 items after validation, not 3", id="four_three_four_knots"),
]


@pytest.mark.parametrize("body, loc, message", RULES)
def test_validation_rule_message(client, body, loc, message):
    error = single_error(client.post("/v1/plan", json=body))
    assert error["loc"] == loc
    assert error["msg"] == message


def test_a_model_level_error_does_not_echo_a_large_body(client):
    body = {"method": "cubic_spline", "times": list(range(500)) + [0], "positions": [0] * 501}
    error = single_error(client.post("/v1/plan", json=body))
    assert error["msg"] == "times must be strictly increasing: times[500]=0.0 <= times[499]=499.0"
    assert "input" not in error


# --- planner errors from the solve ---

def test_invalid_problem_from_the_library_is_located_in_the_body(client):
    error = single_error(client.post("/v1/plan", json={**SPLINE, "sample_period": 1e-9}))
    assert error["loc"] == ["body", "sample_period"]
    assert error["type"] == "invalid_problem"
    assert error["msg"].startswith("sample_period 1e-09 over the duration 2.0 gives 2000000002 samples x 1 joints, above the caps")


def test_infeasible_limits(client):
    body = {"method": "via_points", "times": [0, 1, 2], "positions": [0, 10, 20], "limits": {"velocity": 1}, "enforce_limits": True}
    error = single_error(client.post("/v1/plan", json=body))
    assert error["type"] == "infeasible"
    assert error["loc"] == []
    assert "joint 0 reaches |velocity| 15 > 1 at t=1" in error["msg"]


def test_overflowing_result_is_a_solver_failure(client):
    error = single_error(client.post("/v1/plan", json={"method": "cubic_spline", "times": [0, 1e-200], "positions": [0, 1e9]}))
    assert error["type"] == "solver_failure"
    assert error["msg"] == "the result overflows floating point (non-finite numbers); rescale the units of times or positions"


def test_solver_timeout_is_503(client, monkeypatch):
    def out_of_time(problem):
        raise planner.SolverTimeout("the limit QP ran out of its 10 s budget")

    monkeypatch.setattr(planner, "solve_problem", out_of_time)
    response = client.post("/v1/plan", json=SEED_SPLINE)
    error = single_error(response, status=503)
    assert error == {"loc": [], "msg": "the limit QP ran out of its 10 s budget", "type": "solver_timeout"}
    assert response.headers["retry-after"] == "1"


def test_unexpected_exception_is_a_500_without_traceback(client, monkeypatch):
    def broken(problem):
        raise RuntimeError("secret internal state /etc/passwd")

    monkeypatch.setattr(planner, "solve_problem", broken)
    response = client.post("/v1/plan", json=SEED_SPLINE)
    error = single_error(response, status=500)
    assert error["type"] == "internal_error"
    assert "secret" not in response.text and "RuntimeError" not in response.text


# --- body size cap: 413 ---

@pytest.fixture(scope="module")
def small_cap_client():
    with TestClient(create_app(Settings(max_body_bytes=2_000, warm_up=False)), raise_server_exceptions=False) as test_client:
        yield test_client


def test_body_over_the_cap_with_content_length(small_cap_client):
    body = json.dumps({"method": "cubic_spline", "times": list(range(600)), "positions": list(range(600))})
    assert len(body) > 2_000
    response = post_raw(small_cap_client, body)
    assert response.status_code == 413
    assert response.text == "Content Too Large"


def test_body_over_the_cap_streamed_without_length(small_cap_client):
    chunks = (b" " * 500 for _ in range(10))
    response = small_cap_client.post("/v1/plan", content=chunks, headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert response.json() == {"detail": "Content Too Large"}


def test_body_under_the_cap_is_served(small_cap_client):
    response = small_cap_client.post("/v1/plan", json={**SEED_SPLINE, "samples": 2})
    assert response.status_code == 200
    assert response.json()["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)


def test_default_cap_is_the_settings_value(client):
    assert client.app.max_body_size == Settings().max_body_bytes == 32 * 1024 * 1024


# --- helpers ---

def test_json_safe_replaces_non_finite_numbers():
    assert json_safe({"a": [float("nan"), float("inf"), -float("inf"), 1.5], 2: (None, True)}) == {
        "a": ["NaN", "Infinity", "-Infinity", 1.5],
        "2": [None, True],
    }


def test_settings_from_environment():
    settings = Settings.from_environment({"PLANNER_MAX_BODY_BYTES": "1024", "PLANNER_WARM_UP": "false"})
    assert (settings.max_body_bytes, settings.warm_up) == (1024, False)
    with pytest.raises(ValueError, match="PLANNER_WARM_UP: expected a boolean"):
        Settings.from_environment({"PLANNER_WARM_UP": "maybe"})


def test_body_without_json_content_type_is_422(client):
    response = client.post("/v1/plan", content=b'{"method": "cubic_spline"}', headers={"content-type": "text/plain"})
    error = single_error(response)
    assert error["loc"] == ["body"]
    assert error["msg"] == "Input should be a valid dictionary or object to extract fields from"


def test_unknown_path_and_wrong_method_answer_json(client):
    assert client.get("/v1/nothing").json() == {"detail": "Not Found"}
    assert client.get("/v1/plan").status_code == 405
