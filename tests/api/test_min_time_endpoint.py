"""POST /v1/min-time: the library's comparison over HTTP, its schema and examples, its errors."""

from __future__ import annotations

import pytest

from api.routes.min_time import MethodResult, MinTimeResponse
from api.schemas import SEED_QUINTIC, SEED_SPLINE
from planner.min_time import min_time
from tests.seeds import SEED_000_LIMITED, SEED_004_LIMITED


def test_seed_003_over_http_matches_the_library(client):
    answer = client.post("/v1/min-time", json=SEED_QUINTIC).json()
    library = min_time(SEED_QUINTIC)
    assert answer["methods"]["uniform_scaling"]["duration"] == pytest.approx(2.4028, abs=5e-5)
    assert answer["methods"]["ruckig"]["duration"] == pytest.approx(2.0111, abs=1e-4)
    assert answer["fastest"] == library["fastest"] == "ruckig"
    assert answer["fastest_same_path"] == library["fastest_same_path"] == "toppra"
    for name in ("uniform_scaling", "ruckig", "optimized_durations"):
        assert answer["methods"][name]["duration"] == pytest.approx(library["methods"][name]["duration"], rel=1e-12)


def test_method_subset_with_samples(client):
    body = {**SEED_SPLINE, "methods": ["uniform_scaling", "toppra"], "toppra": {"gridpoints": 100}, "include_samples": True, "samples": 11}
    methods = client.post("/v1/min-time", json=body).json()["methods"]
    assert list(methods) == ["uniform_scaling", "toppra"]
    assert methods["toppra"]["gridpoints"] == 100 and methods["toppra"]["raw_duration"] == pytest.approx(2.3120, abs=5e-4)
    assert methods["toppra"]["duration"] == pytest.approx(2.3249, abs=5e-4)  # certified: 0.56 % over the velocity limit raw
    assert len(methods["toppra"]["samples"]["time"]) == 11


def test_a_failing_method_still_answers_200(client):
    body = {**SEED_SPLINE, "limits": {**SEED_SPLINE["limits"], "jerk": 1e-9}, "methods": ["uniform_scaling", "ruckig"]}
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 200
    methods = response.json()["methods"]
    assert methods["ruckig"]["status"] == "failed" and methods["ruckig"]["message"] and "duration" not in methods["ruckig"]
    assert methods["uniform_scaling"]["status"] == "ok"


@pytest.mark.parametrize(
    ("body", "field", "words"),
    [
        ({k: v for k, v in SEED_SPLINE.items() if k != "limits"}, "cubic_spline", "limits needs at least one of velocity, acceleration or jerk"),
        ({**SEED_SPLINE, "methods": ["toppra", "toppra"]}, None, "twice"),
        ({**SEED_SPLINE, "methods": ["magic"]}, "methods", "uniform_scaling"),
        ({**SEED_SPLINE, "toppra": {"gridpoints": 5}}, "gridpoints", "greater than or equal to 10"),
    ],
)
def test_bad_bodies_get_422_naming_the_field(client, body, field, words):
    response = client.post("/v1/min-time", json=body)
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert any(words in d["msg"] and (field is None or field in d["loc"]) for d in detail), detail


def test_openapi_shows_the_request_model_and_seed_examples(client):
    operation = client.get("/openapi.json").json()["paths"]["/v1/min-time"]["post"]
    content = operation["requestBody"]["content"]["application/json"]
    assert {"seed_001_cubic_spline", "seed_003_quintic_two_joints"} <= set(content["examples"])
    assert "oneOf" in content["schema"] or "$ref" in content["schema"] or "anyOf" in content["schema"]


# every kind of entry: ok, failed (ruckig with a tiny jerk), not_applicable (toppra with jerk; ruckig without
# acceleration), certified (seed 003 toppra), samples, a subnormal limit refused by every method, quintic,
# 4-3-4 and via points
DECLARED_BODIES = [
    SEED_SPLINE,
    {**SEED_QUINTIC, "include_samples": True, "samples": 5},
    {**SEED_SPLINE, "limits": {**SEED_SPLINE["limits"], "jerk": 1e-9}},
    {**SEED_SPLINE, "limits": {"velocity": 250}},
    {**SEED_SPLINE, "limits": {"velocity": 250, "acceleration": 1000, "jerk": 2e5}},
    SEED_000_LIMITED,
    SEED_004_LIMITED,
    {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1e-310, 0], "limits": {"velocity": 5e-324, "acceleration": 5e-324}},
]


@pytest.mark.parametrize("body", DECLARED_BODIES, ids=range(len(DECLARED_BODIES)))
def test_every_returned_field_is_declared_in_the_openapi_models(body):
    result = min_time(body)
    assert set(result) == set(MinTimeResponse.model_fields)
    for name, entry in result["methods"].items():
        undeclared = set(entry) - set(MethodResult.model_fields)
        assert not undeclared, f"{name} returns {undeclared}, not declared in MethodResult"
        MethodResult.model_validate(entry)
    MinTimeResponse.model_validate(result)


def test_the_declared_fields_cover_all_three_statuses():
    statuses = {e["status"] for body in DECLARED_BODIES for e in min_time(body)["methods"].values()}
    assert statuses == {"ok", "failed", "not_applicable"}
