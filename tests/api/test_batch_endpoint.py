"""POST /v1/batch: caps, per-item errors against ``planner.plan``, order and ids, fields, the whole-batch deadline
(a real server), hostile input, and a real Dask scheduler with two workers (loopback only)."""

from __future__ import annotations

import json
import time

import numpy as np
import orjson
import pytest
from fastapi.testclient import TestClient

import planner
from api.app import create_app
from api.deps import get_settings
from api.responses import dumps
from api.routes.batch import CHUNKS_PER_WORKER, DASK_CONNECT_TIMEOUT_S, MAX_CHUNK_ITEMS, chunks_of
from api.settings import SETTINGS, Settings
from planner.messages import bounded_text
from planner.min_time import min_time
from tests.api.conftest import without_solve_time
from tests.held_batch import HOLD_PREFIX
from tests.live_server import free_loopback_port, running_server
from tests.seeds import HEAVY_MIN_TIME, SEED_000, SEED_001, SEED_002, SEED_003, SEED_004
from tests.slow_app import LATE_S, LOADED_MACHINE_S

SEEDS = [SEED_000, SEED_001, SEED_002, SEED_003, SEED_004]
SUMMARY_FIELDS = ["duration", "time_scaling", "limits_check", "peaks"]
INVALID = [
    {"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1]},
    {"method": "cubic_spline", "times": [0, 2, 1], "positions": [0, 1, 0]},
    {"method": "no_such_family", "times": [0, 1], "positions": [0, 1]},
    {"method": "cubic_spline", "times": [0, 1]},
    {"method": "cubic_spline", "times": [0, "1", 2], "positions": [0, 1, 0]},
]


def reference(body: dict):
    """``planner.plan(body)`` as the JSON the service writes (wall time removed), or the PlannerError it raises."""
    try:
        return without_solve_time(orjson.loads(dumps(planner.plan(body))))
    except planner.PlannerError as error:
        return error


def random_splines(count: int, seed: int = 17) -> list[dict]:
    """Cubic splines of 3-8 knots and 1-3 joints with random times and positions (a fixed seed)."""
    rng = np.random.default_rng(seed)
    bodies = []
    for _ in range(count):
        knots, joints = int(rng.integers(3, 9)), int(rng.integers(1, 4))
        times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, knots - 1))])
        positions = rng.uniform(-90, 90, (knots, joints))
        bodies.append({"method": "cubic_spline", "times": times.tolist(), "positions": positions.tolist(), "limits": {"velocity": 200}})
    return bodies


def post_batch(client, kind="plan", items=(), **extra):
    return client.post("/v1/batch", json={"kind": kind, "items": list(items), **extra})


def assert_error(response, status: int, loc: list, message: str) -> dict:
    """``status`` with a detail entry at exactly ``loc`` whose msg holds ``message``; no NaN literal, no traceback."""
    assert response.status_code == status, response.text[:800]
    assert "Traceback" not in response.text

    def reject(token):
        raise AssertionError(f"non-finite literal {token} in a response")

    detail = json.loads(response.text, parse_constant=reject)["detail"]
    matching = [entry for entry in detail if entry["loc"] == loc and message in entry["msg"]]
    assert matching, f"no detail entry at {loc} with {message!r}: {detail}"
    return matching[0]


@pytest.fixture
def settings_override(client):
    """Serve the shared app with other settings for one test: ``settings_override(max_batch_items=3)``."""

    def override(**changes):
        changed = SETTINGS.model_copy(update=changes)
        client.app.dependency_overrides[get_settings] = lambda: changed

    yield override
    client.app.dependency_overrides.pop(get_settings, None)


# ---------- caps ----------


def test_over_max_batch_items_is_422_naming_items_the_cap_and_the_command_line(client, settings_override):
    settings_override(max_batch_items=3)
    assert post_batch(client, items=[SEED_001] * 3, fields=["duration"]).status_code == 200  # at the cap
    entry = assert_error(post_batch(client, items=[SEED_001] * 4), 422, ["body", "items"], "items holds 4 bodies, above the cap of 3")
    assert "PLANNER_MAX_BATCH_ITEMS" in entry["msg"] and "planner batch IN.jsonl OUT.jsonl" in entry["msg"]
    assert entry["type"] == "too_many_items"


def test_the_default_cap_is_1000_and_listed_in_limits(client):
    assert Settings.model_fields["max_batch_items"].default == 1000
    rows = {row["name"]: row for row in client.get("/v1/limits").json()}
    assert rows["max_batch_items"]["env"] == "PLANNER_MAX_BATCH_ITEMS" and rows["max_batch_items"]["value"] == 1000


def test_body_over_the_cap_is_413_naming_the_cap():
    small = TestClient(create_app(Settings(max_body_bytes=4096, warm_up=False)), raise_server_exceptions=False)  # no lifespan: no pool started
    response = post_batch(small, items=[SEED_001] * 40)
    assert len(json.dumps({"kind": "plan", "items": [SEED_001] * 40})) > 4096
    entry = assert_error(response, 413, ["body"], "above the cap 4096 (PLANNER_MAX_BODY_BYTES)")
    assert entry["type"] == "body_too_large"


# ---------- per-item results against planner.plan ----------


def test_five_percent_invalid_among_seed_bodies_each_item_as_planner_plan(client):
    bodies = [*SEEDS * 15, *random_splines(20)]  # 95 valid bodies
    for number, invalid in enumerate(INVALID):  # 5 invalid ones among them, 5 %
        bodies.insert(7 + 19 * number, invalid)
    assert len(bodies) == 100
    response = post_batch(client, items=bodies)
    assert response.status_code == 200, response.text[:800]
    answer = response.json()
    assert [item["id"] for item in answer["items"]] == list(range(100))
    for body, item in zip(bodies, answer["items"], strict=True):
        expected = reference(body)
        if isinstance(expected, planner.PlannerError):
            assert item["status"] == "error"
            assert (item["error"]["type"], item["error"]["message"]) == (expected.kind, bounded_text(expected.message))
            assert item["error"]["errors"] and all({"loc", "msg", "type"} <= set(entry) for entry in item["error"]["errors"])
        else:
            assert item["status"] == "ok", item
            assert without_solve_time(item["result"]) == expected
    assert answer["counts"] == {"ok": 95, "error": 5, "not_run": 0, "error_types": {"invalid_problem": 5}}


def test_order_and_ids_are_kept(client):
    """Item i plans a spline of duration 1 + i / 10: each result's duration says which body it answers."""
    ids = ["first", 17, None, "ünïcode id", -(2**63), None, 2**63 - 1, "", None, "last"]
    items = []
    for index, identifier in enumerate(ids):
        body = {"method": "cubic_spline", "times": [0, 1 + index / 10], "positions": [0, index]}
        items.append(body if identifier is None else {"id": identifier, **body})
    answer = post_batch(client, items=items, fields=["duration"]).json()
    assert [item["id"] for item in answer["items"]] == [index if identifier is None else identifier for index, identifier in enumerate(ids)]
    assert [item["result"]["duration"] for item in answer["items"]] == [1 + index / 10 for index in range(len(ids))]


def test_duplicate_ids_are_refused_naming_both_items(client):
    """One id rule with ``planner batch`` (planner.batch.IdCheck): two equal ids, or an integer id equal to the
    index of an item without one, refuse the batch with 422 at the second item's id."""
    repeated = post_batch(client, items=[{"id": "a", **SEED_001}, SEED_002, {"id": "a", **SEED_003}], fields=["dof"])
    error = assert_error(repeated, 422, ["body", "items", 2, "id"], "items[2] has id 'a', which is also the id of items[0]")
    assert error["type"] == "duplicate_id" and "must be unique" in error["msg"], error
    default = post_batch(client, items=[SEED_001, SEED_002, {"id": 1, **SEED_003}], fields=["dof"])  # items[1] has id 1 already
    assert_error(default, 422, ["body", "items", 2, "id"], "items[2] has id 1, which is also the id of items[1]")
    later = post_batch(client, items=[{"id": 2, **SEED_001}, SEED_002, SEED_003], fields=["dof"])  # items[2]'s default is taken
    assert_error(later, 422, ["body", "items", 2, "id"], "items[2] has no id, so its id is its position 2, which is also the id of items[0]")
    apart = post_batch(client, items=[{"id": 5, **SEED_001}, SEED_002, {"id": "1", **SEED_003}], fields=["dof"]).json()  # "1" is not 1
    assert [(item["id"], item["status"]) for item in apart["items"]] == [(5, "ok"), (1, "ok"), ("1", "ok")]


def test_a_batch_over_several_chunks_uses_both_workers_and_keeps_order(client):
    """600 bodies are 8 chunks on the 2 workers: every result is its own body's (distinct durations)."""
    items = [{"id": f"p{index}", "method": "cubic_spline", "times": [0, 1 + index / 1000], "positions": [0, 1]} for index in range(600)]
    answer = post_batch(client, items=items, fields=["duration"]).json()
    assert [item["id"] for item in answer["items"]] == [f"p{index}" for index in range(600)]
    assert [item["result"]["duration"] for item in answer["items"]] == [1 + index / 1000 for index in range(600)]
    assert answer["counts"]["ok"] == 600


@pytest.mark.parametrize("count", [1, 7, 8, 9, 600, 1000, 2001])
def test_chunks_cover_the_items_once_in_order_and_nearly_equal(count):
    items = list(range(count))
    chunks = chunks_of(items, 2)
    assert [item for chunk in chunks for item in chunk] == items
    assert len(chunks) == min(count, max(CHUNKS_PER_WORKER * 2, -(-count // MAX_CHUNK_ITEMS)))
    assert max(map(len, chunks)) - min(map(len, chunks)) <= 1 and max(map(len, chunks)) <= MAX_CHUNK_ITEMS


# ---------- fields and kinds ----------


def test_fields_keep_only_the_named_keys_with_the_planners_values(client):
    answer = post_batch(client, items=SEEDS, fields=SUMMARY_FIELDS).json()
    for body, item in zip(SEEDS, answer["items"], strict=True):
        expected = reference(body)
        assert set(item["result"]) == set(SUMMARY_FIELDS) & set(expected)
        assert item["result"] == {name: expected[name] for name in SUMMARY_FIELDS if name in expected}
    assert answer["items"][1]["result"]["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)  # seed 001


@pytest.mark.parametrize(
    "fields, message",
    [
        (["duration", "no_such_key"], "'no_such_key' is not a key of a plan response"),
        ([], "fields must be a non-empty list"),
    ],
)
def test_bad_fields_are_422_naming_fields(client, fields, message):
    assert_error(post_batch(client, items=[SEED_001], fields=fields), 422, ["body", "fields"], message)


def test_min_time_kind_answers_as_planner_min_time(client):
    bodies = [{**SEED_001, "methods": ["uniform_scaling", "toppra"]}, {**SEED_003, "methods": ["uniform_scaling"]}, {"method": "cubic_spline"}]
    answer = post_batch(client, kind="min-time", items=bodies, fields=["planned_duration", "fastest", "methods"]).json()
    for body, item in zip(bodies[:2], answer["items"][:2], strict=True):
        expected = min_time(body)
        assert item["result"]["fastest"] == expected["fastest"] and item["result"]["planned_duration"] == expected["planned_duration"]
        for name, method in expected["methods"].items():
            assert item["result"]["methods"][name]["duration"] == pytest.approx(method["duration"], rel=1e-12)
    assert answer["items"][0]["result"]["methods"]["uniform_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)  # seed 001, V = 250
    assert answer["items"][2]["status"] == "error" and answer["items"][2]["error"]["type"] == "invalid_problem"


def test_unknown_kind_is_422_naming_kind(client):
    assert_error(post_batch(client, kind="teleport", items=[SEED_001]), 422, ["body", "kind"], "Input should be 'plan', 'min-time' or 'task-plan'")


# ---------- hostile input ----------


def post_raw(client, raw: str):
    return client.post("/v1/batch", content=raw.encode(), headers={"content-type": "application/json"})


SPLINE = '{"method": "cubic_spline", "times": [0, 1], "positions": [0, 1]}'
HOSTILE = [
    pytest.param('{"kind": "plan", "items": {"a": 1}}', ["body", "items"], "valid list", id="items_an_object"),
    pytest.param('{"kind": "plan", "items": "[]"}', ["body", "items"], "valid list", id="items_a_string"),
    pytest.param('{"kind": "plan"}', ["body", "items"], "Field required", id="items_missing"),
    pytest.param("[1, 2]", ["body"], 'the body must be a JSON object such as {"kind": "plan", "items": [', id="body_an_array"),
    pytest.param('{"kind": "plan", "items": [], "extra": 1}', ["body", "extra"], "Extra inputs are not permitted", id="unknown_key"),
    pytest.param('{"kind": "plan", "items": [], "fields": [["duration"]]}', ["body", "fields", 0], "valid string", id="nested_junk_in_fields"),
    pytest.param(
        '{"kind": "plan", "items": [{"method": "cubic_spline", "times": [0, NaN], "positions": [0, 1]}]}',
        ["body", "items", 0, "times", 1],
        "NaN is not a finite number",
        id="nan_in_an_item",
    ),
    pytest.param(
        '{"kind": "plan", "items": [' + SPLINE + ', {"method": "cubic_spline", "times": [0, 1], "positions": [0, -Infinity]}]}',
        ["body", "items", 1, "positions", 1],
        "-Infinity is not a finite number",
        id="minus_infinity_in_the_second_item",
    ),
    pytest.param('{"kind": "plan", "items": [{"id": NaN}]}', ["body", "items", 0, "id"], "id must be a string or an integer, got float", id="nan_id"),
    pytest.param(
        '{"kind": "plan", "items": [{"id": ' + "9" * 400 + "}]}",
        ["body", "items", 0, "id"],
        "id must be a 64-bit integer",
        id="huge_integer_id",
    ),
    pytest.param(
        '{"kind": "plan", "items": [{"id": "' + "x" * 100_000 + '"}]}',
        ["body", "items", 0, "id"],
        "at most 256 characters, got 100000",
        id="huge_string_id",
    ),
    pytest.param('{"kind": "plan", "items": [{"id": true}]}', ["body", "items", 0, "id"], "got bool", id="boolean_id"),
    pytest.param('{"kind": "plan", "items": [{"id": [1, 2]}]}', ["body", "items", 0, "id"], "got list", id="list_id"),
    pytest.param('{"kind": "plan", "items": [{"id": "\\ud800"}]}', ["body", "items", 0, "id"], "lone surrogate", id="lone_surrogate_id"),
    pytest.param(
        '{"kind": "plan", "items": [{"method": "cubic_spline", "joint_names": ["a\\udfffb"], "times": [0, 1], "positions": [0, 1]}]}',
        ["body", "items", 0, "joint_names", 0],
        "lone surrogate",
        id="lone_surrogate_value",
    ),
    pytest.param(
        '{"kind": "plan", "items": [{"\\ud800": 1}]}', ["body", "items", 0, "\\ud800"], "the key holds a lone surrogate", id="lone_surrogate_key"
    ),
    pytest.param(
        '{"kind": "plan", "items": [{"method": "cubic_spline", "times": ' + "[" * 40 + "]" * 40 + "}]}",
        ["body", "items", 0, "times"],
        "nests arrays or objects more than 32 levels deep",
        id="nested_junk_in_an_item",
    ),
    pytest.param('{"kind": "plan", "items": ' + "[" * 10_000 + "]" * 10_000 + "}", ["body"], "nests arrays or objects too deeply", id="nested_10000"),
]


@pytest.mark.parametrize("raw, loc, message", HOSTILE)
def test_hostile_input_is_4xx_naming_the_field(client, raw, loc, message):
    assert_error(post_raw(client, raw), 422, loc, message)
    answer = post_batch(client, items=[SEED_001], fields=["time_scaling"]).json()  # still serving
    assert answer["items"][0]["result"]["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)


@pytest.mark.parametrize("junk", [None, [1, 2], "junk", 3.5])
def test_an_item_that_is_no_object_is_422_naming_it(client, junk):
    assert_error(post_batch(client, items=[SEED_001, SEED_003, junk]), 422, ["body", "items", 2], "valid dictionary")


# ---------- the request deadline covers the whole batch (a real server) ----------

DEADLINE_S = 4.0


def test_deadline_covers_the_whole_batch_and_names_the_items_not_run():
    """Two quick min-time items, two that hold their worker far past the deadline (by construction: tests.held_batch),
    four more: the answer comes by the deadline plus the pool's grace, the quick ones planned, the held ones stopped at
    the deadline and the last four (never sent) not_run, each saying why; the workers are replaced for the next request."""
    quick = {**SEED_001, "methods": ["uniform_scaling"]}
    items = [{"id": f"quick-{n}", **quick} for n in range(2)] + [{**quick, "id": f"{HOLD_PREFIX}-{n}"} for n in range(2)]
    items += [{"id": f"late-{n}", **quick} for n in range(4)]
    with running_server(env={"PLANNER_REQUEST_DEADLINE_S": str(DEADLINE_S)}, sleep_route=True) as live:
        import httpx

        warm = httpx.post(f"{live.base_url}/v1/batch", json={"kind": "min-time", "items": [quick, quick]}, timeout=LOADED_MACHINE_S)
        started = time.monotonic()
        response = httpx.post(f"{live.base_url}/v1/batch", json={"kind": "min-time", "items": items, "fields": ["fastest"]}, timeout=60)
        elapsed = time.monotonic() - started
        again = httpx.post(f"{live.base_url}/v1/batch", json={"kind": "min-time", "items": [quick]}, timeout=60)  # workers replaced
    assert warm.status_code == 200, warm.text[:800]
    assert response.status_code == 200, response.text[:800]
    assert DEADLINE_S - 0.5 < elapsed < DEADLINE_S + LATE_S, elapsed
    answer = response.json()
    by_id = {item["id"]: item for item in answer["items"]}
    assert [item["id"] for item in answer["items"]] == [item["id"] for item in items]
    assert [by_id[f"quick-{n}"]["status"] for n in range(2)] == ["ok", "ok"]
    assert all(by_id[f"quick-{n}"]["result"]["fastest"] == "uniform_scaling" for n in range(2))
    late = [by_id[f"late-{n}"]["error"] for n in range(4)]
    assert all(error["type"] == "not_run" and "PLANNER_REQUEST_DEADLINE_S" in error["message"] for error in late)
    held = [by_id[f"{HOLD_PREFIX}-{n}"]["error"] for n in range(2)]
    assert all(error["type"] == "not_run" and "ran past the request deadline" in error["message"] for error in held)
    assert answer["counts"]["not_run"] == 6 and answer["counts"]["ok"] == 2
    assert again.status_code == 200 and again.json()["items"][0]["result"]["fastest"] == "uniform_scaling"


def test_nothing_planned_is_503_with_retry_after():
    """A deadline so short that no chunk can be sent: 503, never a 200 of nothing."""
    with TestClient(create_app(Settings(request_deadline_s=0.25, warm_up=False)), raise_server_exceptions=False) as client:
        response = post_batch(client, kind="min-time", items=[HEAVY_MIN_TIME])
    assert response.status_code == 503 and response.headers["retry-after"] == "1"
    assert "PLANNER_REQUEST_DEADLINE_S" in response.json()["detail"][0]["msg"]


# ---------- a real Dask scheduler and two workers ----------


def test_a_real_dask_scheduler_runs_the_batch(dask_cluster):
    bodies = [*SEEDS, *random_splines(12, seed=3), INVALID[0]]
    client = TestClient(create_app(Settings(dask_scheduler=dask_cluster.address, warm_up=False)), raise_server_exceptions=False)
    answer = post_batch(client, items=[{"id": f"b{n}", **body} for n, body in enumerate(bodies)], fields=SUMMARY_FIELDS).json()
    assert [item["id"] for item in answer["items"]] == [f"b{n}" for n in range(len(bodies))]
    for body, item in zip(bodies, answer["items"], strict=True):
        expected = reference(body)
        if isinstance(expected, planner.PlannerError):
            assert item["status"] == "error" and item["error"]["message"] == bounded_text(expected.message)
        else:
            assert item["result"] == {name: expected[name] for name in SUMMARY_FIELDS if name in expected}
    assert answer["counts"] == {"ok": len(bodies) - 1, "error": 1, "not_run": 0, "error_types": {"invalid_problem": 1}}


def test_an_unreachable_dask_scheduler_is_503_naming_it():
    address = f"tcp://127.0.0.1:{free_loopback_port()}"  # nothing listens there
    # a deadline well past the connect timeout: the refused connection is reported, not a deadline racing it on a loaded machine
    deadline_s = 4 * DASK_CONNECT_TIMEOUT_S
    client = TestClient(create_app(Settings(dask_scheduler=address, request_deadline_s=deadline_s, warm_up=False)), raise_server_exceptions=False)
    response = post_batch(client, items=[SEED_001])
    assert response.status_code == 503, response.text[:500]
    assert f"cannot reach the Dask scheduler at {address} (PLANNER_DASK_SCHEDULER)" in response.json()["detail"][0]["msg"]
    assert response.headers["retry-after"] == "1"
