"""Start-up (issue 23 item 20): the server binds and answers at once, /healthz says 503 ``starting`` while the warm-up
runs, GETs are served, POSTs wait for the warm-up (at most their deadline: then 503 with Retry-After), and /healthz
says 200 once it is done. The warm-up is held open by construction (``planner.warm_up`` replaced by one that waits
for the test's release), so nothing here depends on how long a compile takes."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

import planner
from api.app import create_app
from api.schemas import SEED_SPLINE
from api.settings import Settings
from tests.api.conftest import wait_until_warm
from tests.live_server import REPOSITORY, free_loopback_port

OPEN_TIMEOUT_S = 60
DEADLINE_S = 1.0
HELD_SERVE = """
import pathlib, sys, time
import planner
release, port = pathlib.Path(sys.argv[1]), sys.argv[2]
warm_up = planner.warm_up
def held_warm_up():
    while not release.exists():  # held until the test creates the file
        time.sleep(0.05)
    warm_up()
planner.warm_up = held_warm_up
from api.cli import main
sys.exit(main(["serve", "--host", "127.0.0.1", "--port", port, "--log-level", "warning"]))
"""


def first_answer(url: str) -> httpx.Response:
    """The first HTTP answer of ``url``, polling while the port is closed; fails if it never opens."""
    stop = time.monotonic() + OPEN_TIMEOUT_S
    while True:
        with contextlib.suppress(httpx.TransportError):
            return httpx.get(url, timeout=10)
        if time.monotonic() > stop:
            pytest.fail(f"the port did not open within {OPEN_TIMEOUT_S} s while the warm-up was held: the server binds only after it")
        time.sleep(0.1)


@pytest.fixture()
def held_server():
    """``planner serve`` on a free 127.0.0.1 port, its warm-up held until ``release()``; yields (base_url, release)."""
    port = free_loopback_port()
    workdir = Path(tempfile.mkdtemp(prefix="held-warm-up-"))
    release_file = workdir / "release"
    log = tempfile.TemporaryFile()
    process = subprocess.Popen(
        [sys.executable, "-c", HELD_SERVE, str(release_file), str(port)],
        cwd=REPOSITORY,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PLANNER_REQUEST_DEADLINE_S": str(DEADLINE_S), "PLANNER_SOLVER_WORKERS": "1"},
        start_new_session=True,
    )
    try:
        yield f"http://127.0.0.1:{port}", release_file.touch
    finally:
        release_file.touch()  # a held warm-up would hold the shutdown too
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=5)
        log.close()
        release_file.unlink(missing_ok=True)
        workdir.rmdir()


def test_the_server_answers_503_starting_while_it_warms_up_then_200(held_server):
    base_url, release = held_server
    starting = first_answer(f"{base_url}/healthz")
    assert (starting.status_code, starting.json()) == (503, {"status": "starting"})
    problems = httpx.get(f"{base_url}/v1/problems", timeout=10)  # a GET needs no solver: served while starting
    assert problems.status_code == 200 and "seed-001-spline-scaled" in [p["name"] for p in problems.json()]
    assert httpx.get(f"{base_url}/", timeout=10).status_code == 200

    held = httpx.post(f"{base_url}/v1/plan", json=SEED_SPLINE, timeout=30)  # waits for the held warm-up until its deadline
    assert held.status_code == 503 and held.headers["retry-after"] == "1"
    (entry,) = held.json()["detail"]
    assert entry["type"] == "service_starting"
    assert entry["msg"].startswith("the service is still starting") and "PLANNER_REQUEST_DEADLINE_S" in entry["msg"]
    assert httpx.get(f"{base_url}/healthz", timeout=10).json() == {"status": "starting"}

    release()
    stop = time.monotonic() + OPEN_TIMEOUT_S
    while (health := httpx.get(f"{base_url}/healthz", timeout=10)).status_code == 503 and time.monotonic() < stop:
        time.sleep(0.1)
    assert health.status_code == 200 and health.json()["status"] == "ok"
    assert health.json()["solver_workers"]["alive"] == 1
    served = httpx.post(f"{base_url}/v1/plan", json=SEED_SPLINE, timeout=30)
    assert served.status_code == 200
    assert served.json()["time_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)


def test_a_post_during_the_warm_up_waits_for_it_and_is_served(monkeypatch):
    """In process: a POST that arrives while the warm-up is held is answered (200, the seed's numbers) once it ends."""
    release = threading.Event()
    warm_up = planner.warm_up
    monkeypatch.setattr(planner, "warm_up", lambda: (release.wait(timeout=OPEN_TIMEOUT_S), warm_up()))
    app = create_app(Settings(solver_workers=1, request_deadline_s=600))
    answers = []
    with TestClient(app, raise_server_exceptions=False) as client:
        assert client.get("/healthz").json() == {"status": "starting"}
        poster = threading.Thread(target=lambda: answers.append(client.post("/v1/plan", json=SEED_SPLINE)))
        poster.start()
        assert client.get("/v1/limits").status_code == 200  # GETs go on while the POST waits
        assert client.get("/healthz").json() == {"status": "starting"} and not answers
        release.set()
        poster.join(timeout=120)
        assert client.get("/healthz").status_code == 200
    (answer,) = answers
    assert answer.status_code == 200
    assert answer.json()["time_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)


def test_a_failed_warm_up_is_degraded_and_the_posts_go_on(monkeypatch):
    def broken_warm_up():
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(planner, "warm_up", broken_warm_up)
    with TestClient(create_app(Settings(solver_workers=1)), raise_server_exceptions=False) as client:
        wait_until_warm(client)
        assert (client.get("/healthz").status_code, client.get("/healthz").json()) == (503, {"status": "degraded"})
        served = client.post("/v1/plan", json=SEED_SPLINE)
    assert served.status_code == 200 and served.json()["time_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)
