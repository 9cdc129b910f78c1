"""Catalogue of hostile and malformed input (issue 6), tried on every endpoint.

Each case asserts the status, that ``detail`` names the field (``loc``) and the rule (``msg``), that the
response holds no NaN/Infinity literal and no traceback, and that the service still answers seed 001
correctly afterwards. Plan bodies go to /v1/plan, /v1/min-time (with limits added where absent) and
/v1/plot; /v1/problems/{name} gets traversal and non-slug names.
"""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from api.settings import Settings
from tests.seeds import SEED_001

PLAN_ENDPOINTS = ("/v1/plan", "/v1/min-time", "/v1/plot")
SPLINE = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0]}
LIMITS = {"velocity": 10, "acceleration": 100}
VIA_INFEASIBLE = {"method": "via_points", "times": [0, 1, 2], "positions": [0, 10, 20], "limits": {"velocity": 1}, "enforce_limits": True}


def _reject_constant(token: str):
    raise AssertionError(f"non-finite literal {token} in a response")


def assert_clean_error(response, status: int, loc_part, message: str) -> dict:
    """The response is ``status`` with a JSON detail entry whose loc contains ``loc_part`` and whose msg contains ``message``."""
    assert response.status_code == status, response.text[:500]
    assert "Traceback" not in response.text and 'File "' not in response.text
    detail = json.loads(response.text, parse_constant=_reject_constant)["detail"]
    assert isinstance(detail, list) and detail
    matching = [e for e in detail if message in e["msg"] and (loc_part is None or loc_part in e["loc"])]
    assert matching, f"no detail entry with loc containing {loc_part!r} and msg containing {message!r}: {detail}"
    return matching[0]


PLAN_ONLY_RULE = "it applies to POST /v1/plan (planner.plan), not to a min-time request; leave it out"


def rule_for(endpoint: str, loc_part: str, message: str) -> str:
    """The rule a bad value breaks: a plan-only output field (basis) in a min-time body is refused as such, whatever its value."""
    return PLAN_ONLY_RULE if endpoint == "/v1/min-time" and loc_part == "basis" else message


def for_endpoint(endpoint: str, body):
    """A min-time body needs limits: add them unless the case is about them."""
    if endpoint == "/v1/min-time" and isinstance(body, dict) and "limits" not in body:
        return {**body, "limits": LIMITS}
    return body


def post_raw(client, endpoint: str, raw: str):
    return client.post(endpoint, content=raw.encode(), headers={"content-type": "application/json"})


def seed_still_answers(client) -> None:
    answer = client.post("/v1/plan", json=SEED_001).json()
    assert answer["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)
    assert answer["peaks"]["velocity"][0]["value"] == pytest.approx(-308.1115, abs=1e-4)


# --- raw bodies: broken JSON, non-objects, deep nesting, non-finite literals ---

RAW_CASES = [
    pytest.param(
        '{"method": "cubic_spline", "times": [0, 1', "body", "the body is not valid JSON: Expecting ',' delimiter at line 1", id="broken_json"
    ),
    pytest.param("", "body", "Field required", id="empty_body"),
    pytest.param("[1, 2]", "body", "the body must be a JSON object", id="array_body"),
    pytest.param("3", "body", "the body must be a JSON object", id="number_body"),
    pytest.param('"cubic_spline"', "body", "the body must be a JSON object", id="string_body"),
    pytest.param("null", "body", "the body must be a JSON object", id="null_body"),
    pytest.param("[" * 10_000 + "]" * 10_000, "body", "nests arrays or objects too deeply", id="nested_10000_arrays"),
    pytest.param(
        '{"method": "cubic_spline", "times": ' + "[" * 10_000 + "]" * 10_000 + "}",
        "body",
        "nests arrays or objects too deeply",
        id="nested_10000_in_a_field",
    ),
    pytest.param(
        '{"method": "cubic_spline", "times": ' + "[" * 500 + "]" * 500 + ', "positions": [0, 1]}', "times", "valid number", id="nested_500_in_a_field"
    ),
    pytest.param('{"method": "cubic_spline", "times": [0, NaN, 2], "positions": [0, 1, 0]}', "times", "finite number", id="nan_literal"),
    pytest.param(
        '{"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, Infinity, 0]}', "positions", "finite number", id="infinity_literal"
    ),
    pytest.param(
        '{"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "limits": {"velocity": 1, "acceleration": -Infinity}}',
        "acceleration",
        "finite number",
        id="minus_infinity_limit",
    ),
]


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
@pytest.mark.parametrize("raw, loc_part, message", RAW_CASES)
def test_raw_body(client, endpoint, raw, loc_part, message):
    assert_clean_error(post_raw(client, endpoint, raw), 422, loc_part, message)
    seed_still_answers(client)


# --- bodies that parse but break a rule ---

BODY_CASES = [
    # strings or booleans where numbers belong
    pytest.param({**SPLINE, "times": [0, "1", 2]}, "times", "valid number", id="string_time"),
    pytest.param({**SPLINE, "positions": [0, True, 0]}, "positions", "valid number", id="boolean_position"),
    pytest.param({**SPLINE, "samples": True}, "samples", "valid integer", id="boolean_samples"),
    pytest.param(
        {**SPLINE, "limits": {"velocity": "fast"}}, "velocity", "limits.velocity is a positive number in the body's units", id="string_limit"
    ),
    # magnitudes: over the cap, and inside it but overflowing in the computation
    pytest.param({**SPLINE, "times": [0, 1, 2e10]}, "times", "less than or equal to 1000000000", id="time_over_magnitude_cap"),
    pytest.param({**SPLINE, "positions": [0, -1e300, 0]}, "positions", "greater than or equal to -1000000000", id="position_over_cap"),
    pytest.param(
        {"method": "cubic_spline", "times": [0, 1e-200], "positions": [0, 1e9]},
        None,
        "the result overflows floating point",
        id="derivatives_overflow",
    ),
    pytest.param(
        {"method": "quintic", "times": [0, 1e-100], "start": {"position": 0}, "goal": {"position": 1e9}},
        None,
        "the result overflows floating point",
        id="quintic_jerk_overflows",
    ),
    # times: non-increasing, duplicate, near-coincident (closer than 1e-9 of the duration)
    pytest.param(
        {**SPLINE, "times": [0, 2, 1]}, "cubic_spline", "times must be strictly increasing: times[2]=1.0 <= times[1]=2.0", id="decreasing_times"
    ),
    pytest.param({**SPLINE, "times": [0, 1, 1]}, "cubic_spline", "times must be strictly increasing", id="duplicate_times"),
    pytest.param(
        {**SPLINE, "times": [0, 1e-12, 1]},
        "cubic_spline",
        "is too close: every interval must be at least 1e-09 of the duration",
        id="near_coincident_times",
    ),
    # lengths and joint counts
    pytest.param({**SPLINE, "positions": [0, 1]}, "cubic_spline", "positions has 2 entries but times has 3", id="length_mismatch"),
    pytest.param(
        {**SPLINE, "positions": [[0, 1], [1, 2], [0]]}, "cubic_spline", "positions[2] has 1 joint values but positions[0] has 2", id="ragged_joints"
    ),
    pytest.param(
        {**SPLINE, "limits": {"velocity": [1, 2]}},
        "cubic_spline",
        "limits.velocity has 2 joint values but the problem has 1 joints",
        id="limit_joint_count",
    ),
    pytest.param(
        {"method": "quintic", "times": [0, 1], "start": {"position": [0, 1]}, "goal": {"position": [1]}},
        "quintic",
        "goal.position has 1 joint values but start.position has 2",
        id="quintic_joint_count",
    ),
    pytest.param({**SPLINE, "positions": [[0] * 65] * 3}, "positions", "at most 64 items", id="too_many_joints"),
    # knot counts per method
    pytest.param(
        {"method": "four_three_four", "times": [0, 1, 2], "positions": [0, 1, 2]}, "times", "at least 4 items", id="four_three_four_three_knots"
    ),
    pytest.param(
        {"method": "quintic", "times": [0, 1, 2], "start": {"position": 0}, "goal": {"position": 1}},
        "times",
        "at most 2 items",
        id="quintic_three_times",
    ),
    pytest.param({**SPLINE, "times": [0], "positions": [0]}, "times", "at least 2 items", id="spline_one_knot"),
    pytest.param(
        {"method": "cubic_spline", "times": list(range(100_001)), "positions": [0] * 100_001}, "times", "at most 100000 items", id="absurd_knot_count"
    ),
    pytest.param(
        {**VIA_INFEASIBLE, "times": list(range(2_001)), "positions": list(range(2_001))},
        "via_points",
        "enforce_limits accepts at most 2000 knots",
        id="absurd_qp_knot_count",
    ),
    # zero or negative durations, limits and sample periods
    pytest.param(
        {"method": "quintic", "times": [1, 1], "start": {"position": 0}, "goal": {"position": 1}},
        "quintic",
        "times must be strictly increasing",
        id="zero_duration",
    ),
    pytest.param(
        {"method": "quintic", "times": [2, 1], "start": {"position": 0}, "goal": {"position": 1}},
        "quintic",
        "times must be strictly increasing",
        id="negative_duration",
    ),
    pytest.param({**SPLINE, "limits": {"velocity": 0}}, "velocity", "greater than 0", id="zero_limit"),
    pytest.param({**SPLINE, "limits": {"acceleration": [-1]}}, "acceleration", "greater than 0", id="negative_limit"),
    pytest.param({**SPLINE, "sample_period": 0}, "sample_period", "greater than 0", id="zero_sample_period"),
    pytest.param({**SPLINE, "sample_period": -0.1}, "sample_period", "greater than 0", id="negative_sample_period"),
    # sample counts
    pytest.param({**SPLINE, "samples": 0}, "samples", "greater than or equal to 2", id="zero_samples"),
    pytest.param({**SPLINE, "samples": 10**9}, "samples", "less than or equal to 100000", id="billion_samples"),
    pytest.param({**SPLINE, "samples": 10**30}, "samples", "less than or equal to 100000", id="huge_integer_samples"),
    pytest.param(
        {**SPLINE, "positions": [[0] * 64] * 3, "samples": 100_000}, "cubic_spline", "samples x joints = 100000x64", id="samples_times_joints"
    ),
    # unknown enum values and fields
    pytest.param(
        {**SPLINE, "method": "bezier"},
        "body",
        "method 'bezier' is not a method: give one of 'four_three_four', 'cubic_spline', 'quintic', 'via_points', 'trapezoidal' or 'double_s'",
        id="unknown_method",
    ),
    pytest.param({**SPLINE, "basis": "chebyshev"}, "basis", "Input should be 'local', 'normalized' or 'absolute'", id="unknown_basis"),
    pytest.param({**SPLINE, "boundary": "cyclic"}, "boundary", "Input should be 'clamped', 'natural' or 'periodic'", id="unknown_boundary"),
    pytest.param({**VIA_INFEASIBLE, "degree": 4}, "degree", "Input should be 3 or 5", id="unknown_degree"),
    pytest.param({**VIA_INFEASIBLE, "qp_solver": "gurobi"}, "qp_solver", "Input should be 'qpoases' or 'osqp'", id="unknown_qp_solver"),
    pytest.param({**SPLINE, "time_scaling": "stretch"}, "time_scaling", "Input should be 'report', 'apply' or 'none'", id="unknown_scaling"),
    pytest.param({**SPLINE, "tension": 1}, "tension", "'tension' is not a field of method 'cubic_spline'; its fields are ", id="unknown_field"),
    # periodic ends not closed; infeasible limit QP
    pytest.param(
        {**SPLINE, "boundary": "periodic", "positions": [0, 1, 0.5]},
        "cubic_spline",
        "boundary 'periodic' needs the last position equal to the first",
        id="periodic_not_closed",
    ),
    pytest.param(VIA_INFEASIBLE, None, "enforce_limits: the knots and boundary values leave no freedom", id="infeasible_qp_qpoases"),
    pytest.param(
        {**VIA_INFEASIBLE, "qp_solver": "osqp"}, None, "enforce_limits: the knots and boundary values leave no freedom", id="infeasible_qp_osqp"
    ),
]


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
@pytest.mark.parametrize("body, loc_part, message", BODY_CASES)
def test_body_breaking_a_rule(client, endpoint, body, loc_part, message):
    assert_clean_error(client.post(endpoint, json=for_endpoint(endpoint, body)), 422, loc_part, rule_for(endpoint, loc_part, message))
    seed_still_answers(client)


# --- endpoint-specific options ---

MIN_TIME_CASES = [
    pytest.param(
        {**SEED_001, "methods": ["magic"]},
        "methods",
        "Input should be 'uniform_scaling', 'toppra', 'ruckig' or 'optimized_durations'",
        id="unknown_min_time_method",
    ),
    pytest.param({**SEED_001, "methods": ["toppra", "toppra"]}, "cubic_spline", "methods lists 'toppra' twice", id="duplicate_method"),
    pytest.param({**SEED_001, "toppra": {"gridpoints": 10**7}}, "gridpoints", "less than or equal to 20000", id="absurd_gridpoints"),
    pytest.param({**SEED_001, "toppra": {"gridpoints": 0}}, "gridpoints", "greater than or equal to 10", id="zero_gridpoints"),
    pytest.param({**SEED_001, "optimized_durations": {"max_wall_time_s": 1e6}}, "max_wall_time_s", "less than or equal to 15", id="absurd_wall_time"),
    pytest.param({**SEED_001, "optimized_durations": {"max_wall_time_s": 0}}, "max_wall_time_s", "greater than 0", id="zero_wall_time"),
    pytest.param({**SPLINE}, "cubic_spline", "limits needs at least one of velocity, acceleration or jerk (or give a robot", id="limits_required"),
    pytest.param({**SPLINE, "limits": {}}, "cubic_spline", "limits needs at least one of velocity, acceleration or jerk", id="empty_limits"),
    pytest.param(
        {**SEED_001, "include_samples": True, "samples": 50_000}, "cubic_spline", "above the cap 10000 per method", id="included_samples_cap"
    ),
]


@pytest.mark.parametrize("body, loc_part, message", MIN_TIME_CASES)
def test_min_time_option(client, body, loc_part, message):
    assert_clean_error(client.post("/v1/min-time", json=body), 422, loc_part, message)
    seed_still_answers(client)


@pytest.mark.parametrize("endpoint, extra", [("/v1/plan", {}), ("/v1/min-time", {"include_samples": True})])
def test_denormal_sample_period(client, endpoint, extra):
    """5e-324 s over 3 s is an infinite sample count: refused with the caps' message before any allocation."""
    response = client.post(endpoint, json={**SEED_001, **extra, "sample_period": 5e-324})
    assert_clean_error(response, 422, "sample_period" if endpoint == "/v1/plan" else None, "gives unboundedly many samples")


@pytest.mark.parametrize(
    "query, loc_part, message",
    [
        pytest.param("?format=gif", "format", "Input should be 'png' or 'svg'", id="unknown_format"),
        pytest.param("?kind=heatmap", "kind", "Input should be 'plan' or 'min-time'", id="unknown_kind"),
        pytest.param("?jerk=maybe", "jerk", "valid boolean", id="jerk_not_boolean"),
    ],
)
def test_plot_query_option(client, query, loc_part, message):
    assert_clean_error(client.post("/v1/plot" + query, json=SEED_001), 422, loc_part, message)


def test_plot_of_too_many_knots(client):
    body = {"method": "cubic_spline", "times": list(range(5_001)), "positions": [0] * 5_001}
    assert_clean_error(client.post("/v1/plot", json=body), 422, "times", "a plot accepts at most 5000 knots, got 5001")


def test_min_time_with_overflowing_limit_scale_fails_the_method_not_the_request(client):
    body = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1e9], "limits": {"velocity": 1e-300}, "methods": ["uniform_scaling"]}
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 200
    entry = json.loads(response.text, parse_constant=_reject_constant)["methods"]["uniform_scaling"]
    assert entry["status"] == "failed"
    assert "units" in entry["message"] and entry.get("duration") is None  # says to change the units; no number


# --- the problem library: only known names ---


@pytest.mark.parametrize(
    "path",
    [
        "/v1/problems/%2e%2e",
        "/v1/problems/seed-001-spline-bounds.json",
        "/v1/problems/SEED-001-SPLINE-BOUNDS",
        "/v1/problems/seed_001",
        "/v1/problems/seed-001-spline-bounds%00",
        "/v1/problems/" + "a" * 5_000,
        "/v1/problems/__init__",
    ],
)
def test_problem_name_that_is_not_known(client, path):
    response = client.get(path)
    assert response.status_code == 404
    assert "Traceback" not in response.text and "root:" not in response.text
    detail = response.json()["detail"]
    assert detail[0]["loc"] == ["path", "name"]
    assert detail[0]["msg"].startswith("no problem named ") and detail[0]["msg"].endswith("; GET /v1/problems lists them")
    assert len(response.text) < 400  # a long name is cut, not echoed


@pytest.mark.parametrize("path", ["/v1/problems/../../etc/passwd", "/v1/problems/..%2F..%2Fetc%2Fpasswd", "/v1/problems/a/b"])
def test_traversal_outside_the_route_is_plain_404(client, path):
    response = client.get(path)
    assert response.status_code == 404
    assert response.json() == {"detail": "Not Found"}


def test_known_problem_is_served(client):
    assert client.get("/v1/problems/seed-001-spline-bounds").json()["body"]["times"] == [1, 2, 2.5, 4]


# --- body size cap, no debug, no CORS unless configured ---


@pytest.fixture(scope="module")
def small_cap_client():
    with TestClient(create_app(Settings(max_body_bytes=10_000, warm_up=False)), raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
def test_body_over_the_cap_is_413(small_cap_client, endpoint):
    body = for_endpoint(endpoint, {"method": "cubic_spline", "times": list(range(3_000)), "positions": [0] * 3_000})
    response = small_cap_client.post(endpoint, json=body)
    error = assert_clean_error(response, 413, "body", "above the cap 10000 (PLANNER_MAX_BODY_BYTES)")
    assert error["type"] == "body_too_large" and error["msg"].startswith(f"the body is {len(response.request.content)} bytes")


def test_no_debug_mode(client):
    assert client.app.debug is False


def test_no_cors_headers_unless_configured(client):
    preflight = client.options("/v1/plan", headers={"Origin": "http://elsewhere.example", "Access-Control-Request-Method": "POST"})
    assert preflight.status_code == 405
    assert not any(h.lower().startswith("access-control-") for h in preflight.headers)
    answer = client.post("/v1/plan", json=SEED_001, headers={"Origin": "http://elsewhere.example"})
    assert answer.status_code == 200 and "access-control-allow-origin" not in answer.headers


def test_cors_for_a_configured_origin_only():
    app = create_app(Settings(warm_up=False, cors_origins="http://robot.example, http://cell.example"))
    with TestClient(app) as cors_client:
        allowed = cors_client.post("/v1/plan", json=SEED_001, headers={"Origin": "http://cell.example"})
        assert allowed.headers["access-control-allow-origin"] == "http://cell.example"
        other = cors_client.post("/v1/plan", json=SEED_001, headers={"Origin": "http://elsewhere.example"})
        assert "access-control-allow-origin" not in other.headers


def test_the_service_still_answers_every_seed_at_the_end(client):
    seed_still_answers(client)
    answer = client.post("/v1/min-time", json={**SEED_001, "methods": ["uniform_scaling", "ruckig"]}).json()
    assert answer["methods"]["uniform_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)
    assert client.post("/v1/plot?format=svg", json=SEED_001).content.startswith(b"<?xml")


# --- issue 12: the categories found by attacking the running service ---

ISSUE_12_METHODS = "'four_three_four', 'cubic_spline', 'quintic', 'via_points', 'trapezoidal' or 'double_s'"
UNICODE_RULE = "strings and keys must be valid Unicode text"
LIMITED = '"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "limits": {"velocity": 10, "acceleration": 100}'

LONE_SURROGATE_CASES = [  # JSON escapes the parser accepts; a lone surrogate cannot be encoded as UTF-8 (defect 1)
    pytest.param('{"method": "\\ud800", "times": [1, 2], "positions": [1, 2]}', "body", "method '\\ud800' is not a method", id="in_method"),
    pytest.param("{" + LIMITED + ', "\\ud800": 1}', None, UNICODE_RULE, id="in_a_key"),
    pytest.param("{" + LIMITED + ', "basis": "\\ud800"}', "basis", UNICODE_RULE, id="in_basis"),
    pytest.param("{" + LIMITED + ', "joint_names": ["\\udfff"]}', "joint_names", UNICODE_RULE, id="in_joint_names"),
    pytest.param(
        "{" + LIMITED + ', "limits": {"velocity": "\\ud800"}}',
        "velocity",
        "limits.velocity is a positive number in the body's units",
        id="for_a_number",
    ),
]


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
@pytest.mark.parametrize("raw, loc_part, message", LONE_SURROGATE_CASES)
def test_lone_surrogate(client, endpoint, raw, loc_part, message):
    response = post_raw(client, endpoint, raw)
    response.content.decode("utf-8")  # strict UTF-8
    assert_clean_error(response, 422, loc_part, rule_for(endpoint, loc_part, message))
    seed_still_answers(client)


def test_lone_surrogate_in_min_time_methods(client):
    raw = "{" + LIMITED + ', "methods": ["toppra", "\\ud800"]}'
    assert_clean_error(post_raw(client, "/v1/min-time", raw), 422, "methods", UNICODE_RULE)
    seed_still_answers(client)


def test_lone_surrogate_in_a_problem_name(client):
    response = client.get("/v1/problems/%ED%A0%80")
    assert response.status_code == 404 and response.json()["detail"][0]["loc"] == ["path", "name"]


APPLY_OVERFLOW = {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "limits": {"velocity": 1e-150}, "time_scaling": "apply"}


@pytest.mark.parametrize(
    "endpoint, body",
    [
        pytest.param("/v1/plan", APPLY_OVERFLOW, id="plan_in_process"),
        pytest.param("/v1/plan", {**APPLY_OVERFLOW, "positions": [[0] * 3, [1] * 3, [0] * 3], "samples": 100_000}, id="plan_in_a_worker"),
        pytest.param("/v1/plot", APPLY_OVERFLOW, id="plot"),
    ],
)
def test_time_scaling_apply_overflow_is_a_422_that_says_why(client, endpoint, body):
    """Defect 2: a factor above ~5.6e102 overflows factor**3; a result that cannot be represented is a 422."""
    assert_clean_error(client.post(endpoint, json=body), 422, None, "overflow")
    seed_still_answers(client)


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
def test_an_oversized_invalid_input_is_not_echoed_whole(client, endpoint):
    """Defect 7: the error body is bounded (64 KiB), the input cut with a note of its length."""
    from api.errors import MAX_ERROR_BODY_BYTES

    size = 2 * 1024 * 1024
    body = for_endpoint(endpoint, {**SPLINE, "joint_names": ["x" * size], "basis": "y" * size, "z" * size: 1})
    response = client.post(endpoint, json=body)
    assert response.status_code == 422 and len(response.content) <= MAX_ERROR_BODY_BYTES
    assert f"({size} characters, truncated)" in response.text
    seed_still_answers(client)


def test_a_huge_sample_period_keeps_the_start_and_end_samples(client):
    """Defect 8: sample_period >= 1e9 x duration dropped the start sample."""
    body = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "sample_period": 1e9}
    response = client.post("/v1/plan", json=body)
    assert response.status_code == 200
    samples = response.json()["samples"]
    assert samples["time"] == [0.0, 1.0]
    assert samples["position"] == [[0.0], [1.0]]


@pytest.mark.parametrize("method", ["cubic_spline", "via_points"])
def test_an_ill_conditioned_spline_is_a_422_not_a_missed_knot(client, method):
    """Defect 9: knots 0, 1, 2, 1e9 miss the last knot by 2.4e-7; the residual check says ill-conditioned."""
    body = {"method": method, "times": [0, 1, 2, 1e9], "positions": [0, 1, 0, 1], "basis": "normalized"}
    assert_clean_error(client.post("/v1/plan", json=body), 422, None, "ill-conditioned")
    seed_still_answers(client)


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
def test_a_form_encoded_body_says_to_send_json(client, endpoint):
    """curl -d without -H content-type: the body is form data, not JSON."""
    response = client.post(endpoint, data={"method": "cubic_spline", "times": "[0, 1]"})
    assert_clean_error(response, 422, "body", "send JSON with Content-Type: application/json")
    seed_still_answers(client)


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
@pytest.mark.parametrize(
    "body, message",
    [
        pytest.param({"times": [0, 1], "positions": [0, 1]}, f"method is required: give one of {ISSUE_12_METHODS}", id="missing"),
        pytest.param(
            {"method": "spline", "times": [0, 1], "positions": [0, 1]},
            f"method 'spline' is not a method: give one of {ISSUE_12_METHODS}",
            id="unknown",
        ),
        pytest.param(
            {"method": None, "times": [0, 1], "positions": [0, 1]}, f"method null is not a method: give one of {ISSUE_12_METHODS}", id="null"
        ),
    ],
)
def test_a_missing_or_unknown_method_lists_the_methods(client, endpoint, body, message):
    assert_clean_error(client.post(endpoint, json=for_endpoint(endpoint, body)), 422, "body", message)


@pytest.mark.parametrize("endpoint", PLAN_ENDPOINTS)
def test_enforce_limits_on_a_cubic_spline_names_via_points(client, endpoint):
    body = for_endpoint(endpoint, {**SPLINE, "limits": LIMITS, "enforce_limits": True})
    error = assert_clean_error(client.post(endpoint, json=body), 422, "enforce_limits", "is an option of method 'via_points'")
    assert error["msg"] == "'enforce_limits' is an option of method 'via_points', not of 'cubic_spline'"
