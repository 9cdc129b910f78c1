"""Offline docs (/docs, /redoc), the OpenAPI schema, and its worked examples run through the endpoint."""

from __future__ import annotations

import re

import pytest

from planner.families import FAMILIES

CDN_MARKERS = ("cdn.", "unpkg", "googleapis", "jsdelivr", "cdnjs", "https://", "http://")


def referenced_assets(html: str) -> list[str]:
    return re.findall(r'(?:src|href)="([^"]+)"', html)


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_page_names_no_cdn_and_its_assets_answer(client, page):
    response = client.get(page)
    assert response.status_code == 200
    html = response.text
    for marker in CDN_MARKERS:
        assert marker not in html, f"{page} references {marker!r}"
    assets = referenced_assets(html)
    assert assets, f"{page} references no asset"
    for asset in assets:
        assert asset.startswith("/"), asset
        served = client.get(asset)
        assert served.status_code == 200, asset
        assert len(served.content) > 1_000, asset
    scripts = [a for a in assets if a.endswith(".js")]
    assert scripts and all(len(client.get(s).content) > 500_000 for s in scripts)  # the full bundles, not stubs
    assert "/openapi.json" in html


def test_swagger_oauth_redirect_page_is_local(client):
    response = client.get("/docs/oauth2-redirect")
    assert response.status_code == 200
    assert "cdn." not in response.text


@pytest.fixture(scope="module")
def openapi(client):
    response = client.get("/openapi.json")
    assert response.status_code == 200
    return response.json()


def test_request_body_is_the_discriminated_union_with_described_fields(openapi):
    body = openapi["paths"]["/v1/plan"]["post"]["requestBody"]["content"]["application/json"]
    assert body["schema"]["discriminator"]["propertyName"] == "method"
    assert set(body["schema"]["discriminator"]["mapping"]) == set(FAMILIES)
    schemas = openapi["components"]["schemas"]
    spline = schemas["CubicSplineProblem"]["properties"]
    assert spline["times"]["description"] == "N >= 2 knot times in s, strictly increasing."
    assert "clamped" in spline["boundary"]["description"]
    assert schemas["Limits"]["properties"]["velocity"]["description"] == "Max |velocity| per joint (units/s)."


def test_response_schema_is_declared(openapi):
    responses = openapi["paths"]["/v1/plan"]["post"]["responses"]
    assert responses["200"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/PlanResponse"}
    for status in ("413", "422", "503"):
        assert status in responses
    plan_response = openapi["components"]["schemas"]["PlanResponse"]["properties"]
    assert {"method", "dof", "duration", "breaks", "basis", "segments", "knots", "peaks", "limits_check", "time_scaling", "samples", "solver"} <= set(
        plan_response
    )
    assert "healthz" in "".join(openapi["paths"])


SOLVER_PATHS = ("/v1/plan", "/v1/min-time", "/v1/plot", "/v1/task-plan", "/v1/task-plan/plot", "/v1/batch")


@pytest.mark.parametrize("path", SOLVER_PATHS)
def test_error_descriptions_list_every_planner_error_type_of_their_status(openapi, path):
    """A solver path's 422 and 503 descriptions name the ``type`` of each planner error answered with that status, and of
    no other: ``input_crashed_solver`` (a body that kills the solver twice) among the 422s, the pool's errors among the 503s."""
    from api.errors import planner_error_status
    from planner import errors

    kinds = {422: set(), 503: set()}
    for error_class in vars(errors).values():  # every typed error, its status asked of the mapping itself
        if isinstance(error_class, type) and issubclass(error_class, errors.PlannerError) and error_class is not errors.PlannerError:
            kinds[planner_error_status(error_class("x"))].add(error_class.kind)
    responses = openapi["paths"][path]["post"]["responses"]
    for status, expected in kinds.items():
        listed = set(re.findall(r"`([a-z_]+)`", responses[str(status)]["description"].split("Planner error types:")[1]))
        assert listed <= expected, (path, status, listed - expected)
    assert "input_crashed_solver" in responses["422"]["description"]
    assert {"solver_timeout", "worker_unavailable", "solver_queue_full", "request_deadline"} <= set(
        re.findall(r"`([a-z_]+)`", responses["503"]["description"])
    )


# The value each example must reproduce (seed numbers): a new example needs its check here.
EXAMPLE_CHECKS = {
    "seed_001_cubic_spline": lambda r: (
        r["peaks"]["velocity"][0]["value"] == pytest.approx(-308.1115, abs=1e-4)
        and r["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)
        and r["time_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)
    ),
    "seed_000_four_three_four": lambda r: (
        r["segments"][1]["coefficients"][0] == pytest.approx([90, -127.5, 56.25, -6.25], abs=1e-9)
        and r["knots"]["velocity"][1][0] == pytest.approx(22.5, abs=1e-9)
    ),
    "seed_003_quintic_two_joints": lambda r: (
        [p["value"] for p in r["peaks"]["velocity"]] == pytest.approx([-84.375, 1.25], abs=1e-9)
        and r["time_scaling"]["duration"] == pytest.approx(2.4028, abs=1e-4)
        and r["time_scaling"]["binding"]["joint"] == 1
        and r["time_scaling"]["binding"]["quantity"] == "acceleration"
    ),
    "seed_002_timing_law": lambda r: r["segments"][0]["coefficients"][0] == pytest.approx([0, 1, 0, 4, -7, 3], abs=1e-9),
    "seed_004_via_points": lambda r: r["knots"]["velocity"][1] == pytest.approx([1.125, 0], abs=1e-9),
    "ros_profile": lambda r: (
        r["samples"]["joint_names"] == ["shoulder", "elbow"]
        and r["samples"]["points"][-1]["positions"] == pytest.approx([1, -1], abs=1e-9)
        and r["samples"]["points"][2]["time_from_start"] == {"sec": 0, "nanosec": 500_000_000}
    ),
}


def test_every_openapi_example_runs_and_reproduces_its_value(client, openapi):
    examples = openapi["paths"]["/v1/plan"]["post"]["requestBody"]["content"]["application/json"]["examples"]
    assert set(examples) == set(EXAMPLE_CHECKS)
    for name, example in examples.items():
        assert example["summary"] and example["description"]
        response = client.post("/v1/plan", json=example["value"])
        assert response.status_code == 200, (name, response.text)
        assert EXAMPLE_CHECKS[name](response.json()), name


def test_healthz_is_ok_once_warm(client):
    response = client.get("/healthz")
    assert response.status_code == 200
    assert response.json()["status"] == "ok"  # (the pool's strength beside it is tested with the pool)


def test_healthz_is_503_before_the_lifespan_ran():
    from fastapi.testclient import TestClient

    from api.app import create_app
    from api.settings import Settings

    cold = TestClient(create_app(Settings(warm_up=False)))  # not entered: the lifespan has not run
    response = cold.get("/healthz")
    assert response.status_code == 503
    assert response.json() == {"status": "starting"}


def test_the_documented_200_example_is_a_real_answer(openapi):
    example = openapi["paths"]["/v1/plan"]["post"]["responses"]["200"]["content"]["application/json"]["example"]
    assert example["method"] == "four_three_four"
    assert example["segments"][1]["coefficients"][0] == pytest.approx([90, -127.5, 56.25, -6.25], abs=1e-9)


# --- the caps as JSON, and the icon (issue 12) ---


def test_limits_keep_whole_numbers_whole(client):
    """Counts and bytes are JSON integers (33554432, not 33554432.0); seconds and fractions stay numbers."""
    settings = client.app.state.settings
    listed = client.get("/v1/limits").json()
    expected = settings.limits()
    assert [row["env"] for row in listed] == [row["env"] for row in expected]
    for row, reference in zip(listed, expected):
        assert row["value"] == reference["value"]
        assert type(row["value"]) is type(reference["value"]), (row["env"], row["value"])
    by_name = {row["name"]: row["value"] for row in listed}
    assert isinstance(by_name["max_body_bytes"], int) and isinstance(by_name["max_knots"], int)
    assert isinstance(by_name["min_interval_fraction"], float)


def test_limits_schema_declares_integers_or_numbers(openapi):
    value = openapi["components"]["schemas"]["Limit"]["properties"]["value"]
    assert {t["type"] for t in value["anyOf"]} == {"integer", "number"}


def test_favicon_is_an_icon(client):
    from io import BytesIO

    from PIL import Image

    response = client.get("/favicon.ico")
    assert response.status_code == 200
    assert response.headers["content-type"] == "image/x-icon"
    assert response.content[:4] == b"\x00\x00\x01\x00"  # the ICO header: reserved 0, type 1 (icon)
    icon = Image.open(BytesIO(response.content))
    assert icon.format == "ICO" and {(16, 16), (32, 32)} <= set(icon.info["sizes"])
    assert '<link rel="icon" href="/favicon.ico"' in client.get("/").text


@pytest.mark.parametrize("path", ["/v1/plan", "/v1/min-time", "/v1/plot"])
def test_the_413_is_documented_with_the_error_shape(openapi, path):
    """The 413 answer is {"detail": [{"loc", "msg", "type": "body_too_large"}]}, like the 422s."""
    declared = openapi["paths"][path]["post"]["responses"]["413"]["content"]["application/json"]["schema"]
    assert declared == {"$ref": "#/components/schemas/ErrorResponse"}
