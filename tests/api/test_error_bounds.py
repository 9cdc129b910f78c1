"""Every error answer is encodable, bounded and leaves the connection usable (issue 12: defects 1, 3, 7).

* Any JSON the parser accepts gets a 2xx or 4xx, whatever strings it holds (lone surrogates as JSON
  escapes, in values, keys, enums, lists) on every endpoint.
* An error body is at most ``MAX_ERROR_BODY_BYTES``: long inputs are cut with a note of their length,
  and past ``MAX_ERRORS`` entries a last one counts the rest.
* After a 500 or a 413 the keep-alive connection answers the client's next request (real uvicorn
  server on loopback, a raw socket so that nothing reconnects behind the test's back).
"""

from __future__ import annotations

import contextlib
import json
import logging
import socket
import threading
import time

import h11
import pytest
import uvicorn
from fastapi.testclient import TestClient

from api.app import create_app
from api.errors import MAX_ERROR_BODY_BYTES, MAX_ERRORS, ErrorBoundary
from api.settings import Settings
from tests.live_server import free_loopback_port
from tests.seeds import SEED_001

ENDPOINTS = ("/v1/plan", "/v1/min-time", "/v1/plot")
JSON = {"content-type": "application/json"}
SPLINE_LIMITED = '"method": "cubic_spline", "times": [0, 1, 2], "positions": [0, 1, 0], "limits": {"velocity": 10}'


def _reject_constant(token: str):
    raise AssertionError(f"non-finite literal {token} in a response")


def parsed(response) -> dict:
    """The response's JSON, checked to be strict UTF-8 with no NaN/Infinity literal and no traceback."""
    text = response.content.decode("utf-8")  # strict: raises on anything a surrogate could leave behind
    assert "Traceback" not in text
    return json.loads(text, parse_constant=_reject_constant)


# --- defect 1: lone surrogates (JSON escapes the parser accepts) ---

SURROGATE_BODIES = [
    pytest.param('{"method": "\\ud800", "times": [1, 2], "positions": [1, 2]}', id="method"),
    pytest.param("{" + SPLINE_LIMITED + ', "\\ud800": 1}', id="key"),
    pytest.param("{" + SPLINE_LIMITED + ', "\\udfff\\ud800x": {"\\ud800": [1]}}', id="key_with_nested_value"),
    pytest.param("{" + SPLINE_LIMITED + ', "basis": "\\ud800"}', id="basis"),
    pytest.param("{" + SPLINE_LIMITED + ', "boundary": "a\\udc00b"}', id="boundary"),
    pytest.param("{" + SPLINE_LIMITED + ', "methods": ["\\ud800"]}', id="methods"),
    pytest.param("{" + SPLINE_LIMITED + ', "profile_format": "ros", "joint_names": ["\\ud800"]}', id="joint_names"),
    pytest.param("{" + SPLINE_LIMITED + ', "limits": {"\\ud800": 1}}', id="key_in_limits"),
    pytest.param("{" + SPLINE_LIMITED + ', "times": ["\\ud800", 1, 2]}', id="string_for_a_number"),
    pytest.param('"\\ud800"', id="whole_body"),
]


@pytest.mark.parametrize("endpoint", ENDPOINTS)
@pytest.mark.parametrize("raw", SURROGATE_BODIES)
def test_lone_surrogate_gets_a_4xx_on_every_endpoint(client, endpoint, raw):
    response = client.post(endpoint, content=raw.encode(), headers=JSON)
    assert 400 <= response.status_code < 500, response.text[:300]
    detail = parsed(response)["detail"]
    assert detail and all(isinstance(e["msg"], str) for e in detail)


def test_a_lone_surrogate_in_a_string_says_strings_must_be_valid_unicode(client):
    raw = "{" + SPLINE_LIMITED + ', "profile_format": "ros", "joint_names": ["\\ud800"]}'
    error = parsed(client.post("/v1/plan", content=raw.encode(), headers=JSON))["detail"][0]
    assert error["loc"] == ["body", "cubic_spline", "joint_names", 0]
    assert error["msg"].startswith("strings and keys must be valid Unicode text")
    assert error["input"] == "\\ud800"  # echoed as the text of its escape, not as a surrogate


def test_a_lone_surrogate_as_method_is_named_with_the_methods_that_exist(client):
    raw = '{"method": "\\ud800", "times": [1, 2], "positions": [1, 2]}'
    error = parsed(client.post("/v1/plan", content=raw.encode(), headers=JSON))["detail"][0]
    assert (
        error["msg"]
        == "method '\\ud800' is not a method: give one of 'four_three_four', 'cubic_spline', 'quintic', 'via_points', 'trapezoidal' or 'double_s'"
    )


def test_a_valid_unicode_name_is_echoed_in_a_valid_answer(client):
    """Astral-plane characters (a surrogate pair in JSON) are valid: the ROS profile carries them back."""
    raw = "{" + SPLINE_LIMITED + ', "samples": 2, "profile_format": "ros", "joint_names": ["\\ud83e\\udd16 arm"]}'
    response = client.post("/v1/plan", content=raw.encode(), headers=JSON)
    assert response.status_code == 200
    assert parsed(response)["samples"]["joint_names"] == ["\U0001f916 arm"]


@pytest.mark.parametrize("path", ["/v1/problems/%ED%A0%80", "/v1/problems/%80", "/v1/problems/%F0%9F%98%80x"])
def test_problem_names_that_are_not_utf8_get_a_404(client, path):
    response = client.get(path)
    assert response.status_code == 404
    assert parsed(response)["detail"][0]["loc"] == ["path", "name"]


# --- defect 7: error bodies are bounded ---

BIG = 4 * 1024 * 1024  # 64 x the error-body bound; the 30 MiB amplifies the same way


def _big_bodies():
    x = "x" * BIG
    return [
        pytest.param("/v1/plan", json.dumps(x), ["body"], id="string_body"),
        pytest.param("/v1/plan", json.dumps({"method": x}), ["body"], id="method_tag"),
        pytest.param(
            "/v1/plan", json.dumps({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], x: 1}), ["body", "cubic_spline"], id="unknown_key"
        ),
        pytest.param(
            "/v1/min-time",
            json.dumps({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "limits": {"velocity": 1}, "joint_names": [x]}),
            ["body", "cubic_spline", "joint_names", 0],
            id="min_time_joint_name",
        ),
        pytest.param(
            "/v1/plan",
            json.dumps({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "basis": x}),
            ["body", "cubic_spline", "basis"],
            id="enum_value",
        ),
        pytest.param(
            "/v1/plot",
            json.dumps({"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], x: 1}),
            ["body", "cubic_spline"],
            id="plot_unknown_key",
        ),
    ]


@pytest.mark.parametrize("endpoint, raw, loc_start", _big_bodies())
def test_a_large_invalid_body_gets_a_small_error(client, endpoint, raw, loc_start):
    response = client.post(endpoint, content=raw.encode(), headers=JSON)
    assert response.status_code == 422
    assert len(response.content) <= MAX_ERROR_BODY_BYTES, len(response.content)
    detail = parsed(response)["detail"]
    assert detail[0]["loc"][: len(loc_start)] == loc_start
    text = json.dumps(detail)
    assert f"({BIG} characters, truncated)" in text  # cut, and says by how much


def test_the_echoed_input_is_cut_with_a_note(client):
    body = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1], "joint_names": ["y" * 100_000]}
    error = parsed(client.post("/v1/plan", json=body))["detail"][0]
    assert error["msg"] == "String should have at most 64 characters"
    assert error["input"] == "y" * 200 + "... (100000 characters, truncated)"


def test_many_errors_are_counted_not_listed(client):
    n = 100_000
    response = client.post("/v1/plan", json={"method": "cubic_spline", "times": ["a"] * n, "positions": [0] * n})
    assert response.status_code == 422
    assert len(response.content) <= MAX_ERROR_BODY_BYTES
    detail = parsed(response)["detail"]
    assert len(detail) == MAX_ERRORS + 1
    assert [e["loc"] for e in detail[:3]] == [["body", "cubic_spline", "times", i] for i in range(3)]
    assert detail[-1] == {
        "loc": [],
        "type": "more_errors",
        "msg": f"{n - MAX_ERRORS} more errors not shown (the first {MAX_ERRORS} are above); fix those and send again",
    }


def test_long_messages_fit_the_bound_with_the_count_of_the_rest(client):
    """Entries near the size cap each (long keys, long values) still give a body under the bound."""
    body = {"method": "cubic_spline", "times": [0, 1], "positions": [0, 1]}
    body.update({f"{i:03d}" + "k" * 5_000: "v" * 5_000 for i in range(200)})
    response = client.post("/v1/plan", json=body)
    assert response.status_code == 422 and len(response.content) <= MAX_ERROR_BODY_BYTES
    detail = parsed(response)["detail"]
    assert detail[-1]["type"] == "more_errors"
    assert int(detail[-1]["msg"].split()[0]) + len(detail) - 1 == 200


# --- ErrorBoundary, on its own ---


async def _run(app):
    sent = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "method": "GET", "path": "/x", "headers": []}
    await ErrorBoundary(app, max_body_size=1000)(scope, receive, send)
    return sent


def _anyio_run(app):
    import anyio

    return anyio.run(_run, app)


def test_boundary_answers_json_500_for_an_exception_before_any_response(caplog):
    async def app(scope, receive, send):
        raise RuntimeError("escaped every handler")

    with caplog.at_level(logging.ERROR, logger="api"):
        sent = _anyio_run(app)
    assert sent[0]["status"] == 500
    assert json.loads(sent[1]["body"])["detail"][0]["type"] == "internal_error"
    assert [r.getMessage() for r in caplog.records if r.name == "api"] == ["unexpected error on GET /x"]


def test_boundary_swallows_an_exception_after_a_complete_response():
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": 500, "headers": [(b"content-type", b"application/json")]})
        await send({"type": "http.response.body", "body": b"{}"})
        raise RuntimeError("re-raised by ServerErrorMiddleware")

    assert [m["type"] for m in _anyio_run(app)] == ["http.response.start", "http.response.body"]


def test_boundary_reraises_after_a_partial_response():
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"[1,", "more_body": True})
        raise RuntimeError("mid-stream")

    with pytest.raises(RuntimeError, match="mid-stream"):
        _anyio_run(app)


def test_boundary_gives_the_plain_text_413_the_json_shape():
    async def app(scope, receive, send):
        await send({"type": "http.response.start", "status": 413, "headers": [(b"content-type", b"text/plain; charset=utf-8")]})
        await send({"type": "http.response.body", "body": b"Content Too Large"})

    sent = _anyio_run(app)
    assert sent[0]["status"] == 413 and len(sent) == 2
    assert json.loads(sent[1]["body"])["detail"][0]["type"] == "body_too_large"


# --- defect 3: the connection after an error, on a real uvicorn server ---


@contextlib.contextmanager
def uvicorn_server(app):
    """``app`` under uvicorn (h11) in a thread on a free loopback port; yields the port."""
    port = free_loopback_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_config=None, log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while not server.started:
            assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.02)
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=30)


class RawConnection:
    """One TCP connection, HTTP/1.1 keep-alive by h11: requests are sent on it in turn, never reconnected."""

    def __init__(self, port: int):
        self.socket = socket.create_connection(("127.0.0.1", port), timeout=20)
        self.connection = h11.Connection(h11.CLIENT)

    def request(self, method: str, target: str, body: bytes = b"", headers: dict | None = None) -> tuple[int, dict, bytes]:
        fields = [("host", "127.0.0.1"), ("content-length", str(len(body))), *(headers or {}).items()]
        data = self.connection.send(h11.Request(method=method, target=target, headers=fields))
        data += self.connection.send(h11.Data(data=body)) if body else b""
        data += self.connection.send(h11.EndOfMessage())
        self.socket.sendall(data)
        status, response_headers, chunks = None, {}, []
        while True:
            event = self.connection.next_event()
            if event is h11.NEED_DATA:
                received = self.socket.recv(65536)
                if not received:
                    raise ConnectionError("the server closed the connection")
                self.connection.receive_data(received)
            elif isinstance(event, h11.Response):
                status = event.status_code
                response_headers = {k.decode().lower(): v.decode() for k, v in event.headers}
            elif isinstance(event, h11.Data):
                chunks.append(event.data)
            elif isinstance(event, h11.EndOfMessage):
                break
        if self.connection.our_state is h11.DONE and self.connection.their_state is h11.DONE:
            self.connection.start_next_cycle()
        return status, response_headers, b"".join(chunks)

    def close(self):
        self.socket.close()


@pytest.fixture(scope="module")
def failing_server():
    """The real app (small body cap) plus one test-only route that raises, under uvicorn."""
    app = create_app(Settings(warm_up=False, max_body_bytes=10_000))

    def fail() -> None:
        raise RuntimeError("test-only failure")

    app.add_api_route("/test-only/fail", fail, methods=["GET"])
    with uvicorn_server(app) as port:
        yield port


def test_after_a_500_the_keep_alive_connection_answers_the_next_request(failing_server, caplog):
    connection = RawConnection(failing_server)
    try:
        with caplog.at_level(logging.ERROR):
            status, headers, body = connection.request("GET", "/test-only/fail")
        assert status == 500
        assert json.loads(body)["detail"][0]["type"] == "internal_error"
        assert "close" not in headers.get("connection", "")
        status, _, body = connection.request("POST", "/v1/plan", json.dumps({**SEED_001, "samples": 2}).encode(), JSON)
        assert status == 200
        assert json.loads(body)["time_scaling"]["factor"] == pytest.approx(1.2324, abs=1e-4)
    finally:
        connection.close()
    tracebacks = [r for r in caplog.records if r.exc_info and "test-only failure" in str(r.exc_info[1])]
    assert len(tracebacks) == 1, [r.getMessage() for r in tracebacks]  # logged once, not again by uvicorn


def test_after_a_413_the_keep_alive_connection_answers_the_next_request(failing_server):
    connection = RawConnection(failing_server)
    try:
        status, headers, body = connection.request("POST", "/v1/plan", b" " * 50_000, JSON)
        assert status == 413
        assert "close" not in headers.get("connection", "")
        assert json.loads(body) == {
            "detail": [
                {
                    "loc": ["body"],
                    "type": "body_too_large",
                    "msg": "the body is 50000 bytes, above the cap 10000 (PLANNER_MAX_BODY_BYTES); send a smaller body (fewer knots or joints) or raise the cap",
                }
            ]
        }
        status, _, body = connection.request("GET", "/v1/limits")
        assert status == 200 and json.loads(body)[0]["value"] == 10_000
    finally:
        connection.close()


def test_after_a_422_the_keep_alive_connection_answers_the_next_request(failing_server):
    connection = RawConnection(failing_server)
    try:
        status, _, _ = connection.request("POST", "/v1/plan", b'{"method": "\\ud800"}', JSON)
        assert status == 422
        status, _, _ = connection.request("GET", "/v1/limits")
        assert status == 200
    finally:
        connection.close()


def test_no_fault_route_in_the_product(client):
    assert not [r for r in client.app.openapi()["paths"] if "test-only" in r]
    assert client.get("/test-only/fail").status_code == 404


def test_a_500_in_process_keeps_the_json_shape():
    app = create_app(Settings(warm_up=False))

    def fail() -> None:
        raise RuntimeError("secret")

    app.add_api_route("/test-only/fail", fail, methods=["GET"])
    with TestClient(app) as local:  # raise_server_exceptions left on: the boundary keeps it from the server
        response = local.get("/test-only/fail")
    assert response.status_code == 500 and "secret" not in response.text
    assert response.json()["detail"][0]["type"] == "internal_error"
