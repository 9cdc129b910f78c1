"""Issue 12: POST /v1/plot declares its body as the /v1/plan and /v1/min-time unions (docs show the fields;
``{}`` is invalid in the schema and a 422 at the service, for both kinds)."""

from __future__ import annotations

import jsonschema_rs
import pytest

from api.schemas import SEED_QUINTIC, SEED_SPLINE


def request_schema(openapi: dict, path: str) -> dict:
    return openapi["paths"][path]["post"]["requestBody"]["content"]["application/json"]["schema"]


@pytest.fixture(scope="module")
def openapi(client):
    return client.get("/openapi.json").json()


def test_the_plot_body_is_either_request_union(openapi):
    schema = request_schema(openapi, "/v1/plot")
    plan_union, min_time_union = schema["anyOf"]
    for union, path in ((plan_union, "/v1/plan"), (min_time_union, "/v1/min-time")):
        # the same component schemas as that endpoint (/v1/min-time also takes task-plan bodies, which /v1/plot does not draw)
        assert union["oneOf"] == [r for r in request_schema(openapi, path)["oneOf"] if r["$ref"] != "#/components/schemas/TaskMinTimeRequest"]
        assert union["discriminator"]["propertyName"] == "method"
        for ref in union["oneOf"]:
            name = ref["$ref"].removeprefix("#/components/schemas/")
            assert {"method", "limits"} <= set(openapi["components"]["schemas"][name]["properties"])  # /docs shows the fields


@pytest.mark.parametrize(("body", "valid"), [({}, False), ({"method": "cubic_spline"}, False), (SEED_SPLINE, True), (SEED_QUINTIC, True)])
def test_the_declared_schema_accepts_the_seeds_and_refuses_an_empty_body(openapi, body, valid):
    document = {**request_schema(openapi, "/v1/plot"), "components": openapi["components"]}
    assert jsonschema_rs.validator_for(document).is_valid(body) is valid


@pytest.mark.parametrize("kind", ["plan", "min-time"])
def test_an_empty_body_is_422_for_both_kinds(client, kind):
    response = client.post(f"/v1/plot?kind={kind}", json={})
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"][0] == "body"
