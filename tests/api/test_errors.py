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
    assert error["msg"].startswith("'speed' is not a field of method 'cubic_spline'")
    assert error["input"] == "Infinity"


def test_non_finite_literal_in_a_string_field(client):
    raw = '{"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "joint_names": [NaN]}'
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body", "cubic_spline", "joint_names", 0]
    assert error["msg"] == "Input should be a valid string"
    assert error["input"] == "NaN"


# --- malformed bodies ---


@pytest.mark.parametrize("raw", ['{"method": "cubic_spline", "times": [0, 1', '{\n  "method": "cubic_spline",\n  "times": [0 1]\n}', "{'method': 1}"])
def test_broken_json_names_the_parser_message_and_the_place(client, raw):
    with pytest.raises(json.JSONDecodeError) as parser:  # the reference: the standard library's own parser
        json.loads(raw)
    error = single_error(post_raw(client, raw))
    assert error["type"] == "json_invalid"
    assert error["loc"] == ["body", parser.value.pos]
    reason = parser.value
    assert error["msg"] == f"the body is not valid JSON: {reason.msg} at line {reason.lineno}, column {reason.colno} (character {reason.pos})"


def test_empty_body(client):
    error = single_error(post_raw(client, ""))
    assert (error["loc"], error["msg"], error["type"]) == (["body"], "Field required", "missing")


OBJECT_NEEDED = 'the body must be a JSON object such as {"method": "cubic_spline", "times": [...], "positions": [...]}'
METHODS = "'four_three_four', 'cubic_spline', 'quintic', 'via_points', 'trapezoidal' or 'double_s'"


@pytest.mark.parametrize(
    "raw, kind", [("[1, 2]", "a JSON array"), ("3", "a number"), ('"cubic_spline"', "a string"), ("null", "null"), ("true", "a boolean")]
)
def test_non_object_body(client, raw, kind):
    error = single_error(post_raw(client, raw))
    assert error["loc"] == ["body"]
    assert error["msg"] == f"{OBJECT_NEEDED}, not {kind}"


@pytest.mark.parametrize("endpoint", ["/v1/plan", "/v1/min-time"])
@pytest.mark.parametrize("method, shown", [("bezier", "'bezier'"), (3, "3"), (None, "null"), ("", "''")])
def test_unknown_method_lists_the_methods(client, endpoint, method, shown):
    error = single_error(client.post(endpoint, json={"method": method, "times": [0, 1], "positions": [0, 1]}))
    assert error["type"] == "union_tag_invalid"
    assert error["loc"] == ["body"]
    assert error["msg"] == f"method {shown} is not a method: give one of {METHODS}"


@pytest.mark.parametrize("endpoint", ["/v1/plan", "/v1/min-time"])
def test_missing_method_lists_the_methods(client, endpoint):
    error = single_error(client.post(endpoint, json={"times": [0, 1], "positions": [0, 1]}))
    assert error["type"] == "union_tag_not_found"
    assert error["msg"] == f"method is required: give one of {METHODS}"


def test_the_listed_methods_are_the_request_models_families():
    """The message's list is the union's members, not a written list."""
    from typing import get_args

    from planner.families import PlanProblem

    members = get_args(get_args(PlanProblem)[0])
    assert (
        METHODS
        == ", ".join(f"'{get_args(m.model_fields['method'].annotation)[0]}'" for m in members[:-1])
        + f" or '{get_args(members[-1].model_fields['method'].annotation)[0]}'"
    )


# --- an option of another family, or of another endpoint ---


@pytest.mark.parametrize(
    "endpoint, body, loc, message",
    [
        pytest.param(
            "/v1/plan",
            {**SPLINE, "enforce_limits": True},
            ["body", "cubic_spline", "enforce_limits"],
            "'enforce_limits' is an option of method 'via_points', not of 'cubic_spline'",
            id="enforce_limits_on_spline",
        ),
        pytest.param(
            "/v1/plan",
            {**SPLINE, "qp_solver": "osqp"},
            ["body", "cubic_spline", "qp_solver"],
            "'qp_solver' is an option of method 'via_points', not of 'cubic_spline'",
            id="qp_solver_on_spline",
        ),
        pytest.param(
            "/v1/plan",
            {**SPLINE, "start_acceleration": 0},
            ["body", "cubic_spline", "start_acceleration"],
            "'start_acceleration' is an option of method 'four_three_four' or 'via_points', not of 'cubic_spline'",
            id="two_owners",
        ),
        pytest.param(
            "/v1/plan",
            {"method": "quintic", "times": [0, 1], "start": {"position": 0}, "goal": {"position": 1}, "boundary": "natural"},
            ["body", "quintic", "boundary"],
            "'boundary' is an option of method 'cubic_spline', not of 'quintic'",
            id="boundary_on_quintic",
        ),
        pytest.param(
            "/v1/min-time",
            {**SPLINE, "limits": {"velocity": 1}, "enforce_limits": True},
            ["body", "cubic_spline", "enforce_limits"],
            "'enforce_limits' is an option of method 'via_points', not of 'cubic_spline'",
            id="min_time_enforce_limits_on_spline",
        ),
        pytest.param(
            "/v1/plan",
            {**SPLINE, "methods": ["toppra"]},
            ["body", "cubic_spline", "methods"],
            "'methods' is an option of a min-time request (POST /v1/min-time, planner.min_time), not of a plan",
            id="min_time_option_on_plan",
        ),
        pytest.param(
            "/v1/plan",
            {**SPLINE, "limits": {"snap": 1}},
            ["body", "cubic_spline", "limits", "snap"],
            "'snap' is not a field of limits; its fields are velocity, acceleration, jerk, position",
            id="nested_unknown",
        ),
        pytest.param(
            "/v1/plan",
            {"method": "quintic", "times": [0, 1], "start": {"position": 0, "jerk": 0}, "goal": {"position": 1}},
            ["body", "quintic", "start", "jerk"],
            "'jerk' is not a field of start; its fields are position, velocity, acceleration",
            id="boundary_state_unknown",
        ),
        pytest.param(
            "/v1/min-time",
            {**SPLINE, "limits": {"velocity": 1}, "toppra": {"grid": 10}},
            ["body", "cubic_spline", "toppra", "grid"],
            "'grid' is not a field of toppra (did you mean 'gridpoints'?); its fields are gridpoints",
            id="min_time_option_unknown",
        ),
    ],
)
def test_an_unknown_option_names_where_it_belongs(client, endpoint, body, loc, message):
    error = single_error(client.post(endpoint, json=body))
    assert error["type"] == "extra_forbidden"
    assert (error["loc"], error["msg"]) == (loc, message)


def test_the_owner_of_an_option_is_read_from_the_family_models():
    """Every option of one family that another lacks is named with its owner(s): derived, checked over all pairs."""
    from typing import get_args

    from planner.families import PlanProblem
    from planner.messages import clear_errors

    models = {get_args(m.model_fields["method"].annotation)[0]: m for m in get_args(get_args(PlanProblem)[0])}
    checked = 0
    for method, model in models.items():
        for other_model in models.values():
            for field in set(other_model.model_fields) - set(model.model_fields):
                (entry,) = clear_errors([{"loc": (method, field), "msg": "Extra inputs are not permitted", "type": "extra_forbidden"}], PlanProblem)
                owners = [m for m, cls in models.items() if field in cls.model_fields]
                assert entry["msg"].startswith(f"'{field}' is an option of method ") and all(f"'{o}'" in entry["msg"] for o in owners)
                checked += 1
    assert checked > 10


def test_an_unknown_field_lists_the_fields_of_its_method(client):
    error = single_error(client.post("/v1/plan", json={**SPLINE, "tension": 1}))
    assert error["msg"].startswith("'tension' is not a field of method 'cubic_spline'; its fields are times, positions, limits, ")
    assert "boundary, start_velocity, end_velocity" in error["msg"] and "method" not in error["msg"].split("fields are")[1]


# --- bodies that are not JSON ---


def test_a_form_encoded_body_says_to_send_json(client):
    """curl -d without -H content-type sends application/x-www-form-urlencoded."""
    error = single_error(client.post("/v1/plan", data={"method": "cubic_spline", "times": "0"}))
    assert error["loc"] == ["body"]
    assert error["msg"] == (
        "the body was not read as JSON (Content-Type: application/x-www-form-urlencoded): send JSON with Content-Type: application/json"
    )


# --- the schema's rules, each with its message ---

RULES = [
    pytest.param(
        {**SPLINE, "times": [0, 2, 2]}, ["body", "cubic_spline"], "times must be strictly increasing: times[2]=2.0 <= times[1]=2.0", id="times_order"
    ),
    pytest.param(
        {**SPLINE, "positions": [0, 1]},
        ["body", "cubic_spline"],
        "positions has 2 entries but times has 3; give one position per time",
        id="positions_count",
    ),
    pytest.param(
        {**SPLINE, "positions": [[0, 1], [1, 2], [0]]},
        ["body", "cubic_spline"],
        "positions[2] has 1 joint values but positions[0] has 2; every entry needs one value per joint",
        id="joint_count",
    ),
    pytest.param(
        {**SPLINE, "positions": [0, [1, 2], 0]},
        ["body", "cubic_spline"],
        "positions: entries mix numbers and lists (positions[0] and positions[1]); use lists of one value per joint everywhere",
        id="mixed_joint_values",
    ),
    pytest.param(
        {**SPLINE, "limits": {"velocity": [1, 2]}},
        ["body", "cubic_spline"],
        "limits.velocity has 2 joint values but the problem has 1 joints",
        id="limit_joint_count",
    ),
    pytest.param(
        {**SPLINE, "time_scaling": "apply"},
        ["body", "cubic_spline"],
        "time_scaling 'apply' needs limits (velocity, acceleration or jerk)",
        id="scaling_needs_limits",
    ),
    pytest.param(
        {**SPLINE, "samples": 10, "sample_period": 0.1}, ["body", "cubic_spline"], "give samples or sample_period, not both", id="samples_or_period"
    ),
    pytest.param(
        {**SPLINE, "joint_names": ["a", "b"]},
        ["body", "cubic_spline"],
        "joint_names has 2 names but the problem has 1 joints",
        id="joint_names_count",
    ),
    pytest.param(
        {**SPLINE, "boundary": "periodic", "positions": [0, 1, 0.5]},
        ["body", "cubic_spline"],
        "boundary 'periodic' needs the last position equal to the first: joint 0 has positions[0]=0.0 and positions[-1]=0.5",
        id="periodic_ends",
    ),
    pytest.param(
        {**SPLINE, "boundary": "natural", "start_velocity": 1},
        ["body", "cubic_spline"],
        "start_velocity/end_velocity apply to boundary 'clamped' only, not 'natural'",
        id="clamped_only",
    ),
    pytest.param(
        {**SEED_VIA_POINTS, "enforce_limits": True},
        ["body", "via_points"],
        "enforce_limits needs limits (position, velocity, acceleration or jerk)",
        id="enforce_needs_limits",
    ),
    pytest.param(
        {**SEED_VIA_POINTS, "minimize": "snap"},
        ["body", "via_points"],
        "minimize 'snap' is identically zero for degree 3; use acceleration or jerk",
        id="snap_degree_3",
    ),
    pytest.param(
        {"method": "quintic", "times": [0, 1], "start": {"position": [0, 1]}, "goal": {"position": 1}},
        ["body", "quintic"],
        "goal.position has 1 joint values but start.position has 2; both need one value per joint",
        id="quintic_joints",
    ),
    pytest.param(
        {**SPLINE, "times": [0, True, 2]}, ["body", "cubic_spline", "times", 1], "Input should be a valid number", id="boolean_is_not_a_number"
    ),
    pytest.param(
        {**SPLINE, "times": [0, "1", 2]}, ["body", "cubic_spline", "times", 1], "Input should be a valid number", id="string_is_not_a_number"
    ),
    pytest.param(
        {**SPLINE, "times": [0, 1, 2e10]},
        ["body", "cubic_spline", "times", 2],
        "Input should be less than or equal to 1000000000",
        id="magnitude_cap",
    ),
    pytest.param({**SPLINE, "samples": 1}, ["body", "cubic_spline", "samples"], "Input should be greater than or equal to 2", id="samples_min"),
    pytest.param({**SPLINE, "samples": 2.5}, ["body", "cubic_spline", "samples"], "Input should be a valid integer", id="samples_integer"),
    pytest.param(
        {**SPLINE, "basis": "chebyshev"}, ["body", "cubic_spline", "basis"], "Input should be 'local', 'normalized' or 'absolute'", id="basis_enum"
    ),
    pytest.param(
        {**SPLINE, "times": [0]}, ["body", "cubic_spline", "times"], "List should have at least 2 items after validation, not 1", id="too_few_knots"
    ),
    pytest.param(
        {**SPLINE, "velocity_limit": 1},
        ["body", "cubic_spline", "velocity_limit"],
        "'velocity_limit' is not a field of method 'cubic_spline' (did you mean 'end_velocity'?); its fields are times, positions, "
        "limits, samples, sample_period, duration_rounding, basis, time_scaling, profile_format, joint_names, robot, boundary, start_velocity, end_velocity",
        id="extra_field",
    ),
    pytest.param(
        {"method": "four_three_four", "times": [0, 1, 2], "positions": [0, 1, 2, 3]},
        ["body", "four_three_four", "times"],
        "List should have at least 4 items after validation, not 3",
        id="four_three_four_knots",
    ),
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
    error = single_error(post_raw(small_cap_client, body), status=413)
    assert error == {
        "loc": ["body"],
        "type": "body_too_large",
        "msg": f"the body is {len(body)} bytes, above the cap 2000 (PLANNER_MAX_BODY_BYTES); "
        "send a smaller body (fewer knots or joints) or raise the cap",
    }


def test_body_over_the_cap_streamed_without_length(small_cap_client):
    chunks = (b" " * 500 for _ in range(10))
    response = small_cap_client.post("/v1/plan", content=chunks, headers={"content-type": "application/json"})
    error = single_error(response, status=413)
    assert error == {
        "loc": ["body"],
        "type": "body_too_large",
        "msg": "the body is more than 2000 bytes, above the cap 2000 (PLANNER_MAX_BODY_BYTES); "
        "send a smaller body (fewer knots or joints) or raise the cap",
    }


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


def test_settings_from_environment(monkeypatch):
    monkeypatch.setenv("PLANNER_MAX_BODY_BYTES", "1024")
    monkeypatch.setenv("PLANNER_WARM_UP", "false")
    settings = Settings()
    assert (settings.max_body_bytes, settings.warm_up) == (1024, False)
    monkeypatch.setenv("PLANNER_WARM_UP", "maybe")
    with pytest.raises(ValueError, match="PLANNER_WARM_UP"):
        Settings()


def test_body_without_json_content_type_is_422(client):
    response = client.post("/v1/plan", content=b'{"method": "cubic_spline"}', headers={"content-type": "text/plain"})
    error = single_error(response)
    assert error["loc"] == ["body"]
    assert error["msg"] == "the body was not read as JSON (Content-Type: text/plain): send JSON with Content-Type: application/json"


def test_unknown_path_and_wrong_method_answer_json(client):
    assert client.get("/v1/nothing").json() == {"detail": "Not Found"}
    assert client.get("/v1/plan").status_code == 405


@pytest.mark.parametrize("endpoint", ["/v1/plan", "/v1/min-time"])
def test_a_state_given_as_a_list_says_what_a_state_is(client, endpoint):
    """Issue 23: "start": [0] got pydantic's "Input should be a valid dictionary or object to extract fields from"."""
    body = {"method": "quintic", "times": [0, 2], "start": [0], "goal": {"position": [90]}, "limits": {"velocity": 250}}
    entry = single_error(client.post(endpoint, json=body))
    assert entry["loc"] == ["body", "quintic", "start"]
    assert entry["msg"] == (
        'start is a state, a JSON object {"position": ..., "velocity": ..., "acceleration": ...} '
        '(position required; velocity, acceleration optional), not a JSON array; e.g. "start": {"position": [0]}'
    )


def test_a_limit_with_a_unit_says_limits_are_numbers_in_the_bodys_units(client):
    body = {"method": "quintic", "times": [0, 2], "start": {"position": 0}, "goal": {"position": 90}, "limits": {"velocity": "90 deg/s"}}
    entry = single_error(client.post("/v1/plan", json=body))
    assert entry["loc"][:4] == ["body", "quintic", "limits", "velocity"]
    assert entry["msg"].startswith("limits.velocity is a positive number in the body's units (units/s, units being the positions'")
    assert entry["msg"].endswith("not '90 deg/s'") and entry["input"] == "90 deg/s"
