"""The real server: ``planner serve`` as a subprocess on a free loopback port, talked to with httpx."""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import pytest

from api.schemas import SEED_FOUR_THREE_FOUR, SEED_SPLINE

REPOSITORY = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 60
BODY_CAP = 100_000


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def running_server(*extra_args: str, env: dict | None = None, pid_out: list | None = None):
    """Start ``planner serve`` on 127.0.0.1, wait for /healthz 200, yield its base URL, always stop it.
    ``pid_out``, a list, receives the server's pid."""
    port = free_loopback_port()
    log = tempfile.TemporaryFile()
    command = [sys.executable, "-m", "planner.cli", "serve", "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning", *extra_args]
    process = subprocess.Popen(
        command, cwd=REPOSITORY, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})}, start_new_session=True
    )
    base_url = f"http://127.0.0.1:{port}"
    if pid_out is not None:
        pid_out.append(process.pid)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if process.poll() is not None:
                log.seek(0)
                raise RuntimeError(f"server exited with {process.returncode}:\n{log.read().decode(errors='replace')}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{base_url}/healthz", timeout=1).status_code == 200:
                    break
            if time.monotonic() > deadline:
                raise RuntimeError(f"server not healthy after {START_TIMEOUT_S} s")
            time.sleep(0.1)
        yield base_url
    finally:
        if process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=5)
        log.close()


@pytest.fixture(scope="module")
def server():
    with running_server(env={"PLANNER_MAX_BODY_BYTES": str(BODY_CAP)}) as base_url:
        with httpx.Client(base_url=base_url, timeout=30) as client:
            yield client


def test_healthz(server):
    response = server.get("/healthz")
    assert response.status_code == 200
    assert response.json() == {"status": "ok"}


def test_seed_spline_over_the_wire(server):
    response = server.post("/v1/plan", json=SEED_SPLINE)
    assert response.status_code == 200
    assert response.headers["content-type"] == "application/json"
    answer = response.json()
    assert answer["peaks"]["velocity"][0]["value"] == pytest.approx(-308.1115, abs=1e-4)
    assert answer["time_scaling"]["duration"] == pytest.approx(3.6973, abs=1e-4)


def test_keep_alive_requests_on_one_connection(server):
    for _ in range(20):
        answer = server.post("/v1/plan", json=SEED_FOUR_THREE_FOUR).json()
        assert answer["segments"][1]["coefficients"][0] == pytest.approx([90, -127.5, 56.25, -6.25], abs=1e-9)


def test_nan_literal_over_the_wire_is_422(server):
    raw = b'{"method": "cubic_spline", "times": [0, NaN], "positions": [0, 1]}'
    response = server.post("/v1/plan", content=raw, headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert response.json()["detail"][0]["msg"] == "Input should be a finite number"


def test_ros_profile_over_the_wire(server):
    body = {**SEED_SPLINE, "samples": 4, "profile_format": "ros", "joint_names": ["base"]}
    ros = server.post("/v1/plan", json=body).json()["samples"]
    assert ros["joint_names"] == ["base"]
    assert ros["points"][-1]["time_from_start"] == {"sec": 3, "nanosec": 0}


def test_body_cap_from_the_environment_gives_413(server):
    body = {"method": "cubic_spline", "times": list(range(20_000)), "positions": [0] * 20_000}
    response = server.post("/v1/plan", json=body)
    assert response.status_code == 413


def test_docs_and_their_assets_are_served(server):
    html = server.get("/docs").text
    assert "swagger-ui-bundle.js" in html and "cdn." not in html
    assert server.get("/static-offline-docs/swagger-ui-bundle.js").status_code == 200
    assert server.get("/openapi.json").json()["info"]["title"] == "Trajectory planner"
