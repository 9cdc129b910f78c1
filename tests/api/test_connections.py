"""Issue 12 on the real server: bounded connections with a request-head timeout (defect 6), and a client
disconnect that cancels its worker task (defect 14). Loopback only, a bounded number of sockets."""

from __future__ import annotations

import os
import socket
import time

import httpx
import pytest

from api.serving import connection_budget
from api.settings import Settings
from tests.live_server import running_server
from tests.seeds import SEED_003
from tests.slow_app import LOADED_MACHINE_S, SLEEP_PAST_ANY_DEADLINE_S, SLEEP_ROUTE

MAX_CONNECTIONS = 64
IDLE_SOCKETS = 300
HEAD_TIMEOUT_S = 1.0


def open_fds(pid: int) -> int:
    return len(os.listdir(f"/proc/{pid}/fd"))


def closed_by_server(sock: socket.socket) -> bool:
    sock.setblocking(False)
    try:
        return sock.recv(1) == b""
    except BlockingIOError:
        return False
    except (ConnectionResetError, BrokenPipeError):
        return True


def test_idle_connections_are_bounded_and_timed_out():
    env = {"PLANNER_MAX_CONNECTIONS": str(MAX_CONNECTIONS), "PLANNER_TIMEOUT_REQUEST_HEAD_S": str(HEAD_TIMEOUT_S)}
    with running_server("--log-level", "info", env=env) as live:
        baseline = open_fds(live.pid)
        log_before = len(live.log_text())
        idle = [socket.create_connection(("127.0.0.1", live.port)) for _ in range(IDLE_SOCKETS)]
        trickling = socket.create_connection(("127.0.0.1", live.port))
        trickling.sendall(b"GET /healthz HTTP/1.1\r\nHost: slow")  # a head that never completes
        try:
            # the oldest idle connections made room: the server holds at most the cap (its fds say so); polled, bounded
            assert wait_for(lambda: open_fds(live.pid) <= baseline + MAX_CONNECTIONS + 2), open_fds(live.pid)
            response = httpx.get(f"{live.base_url}/healthz", timeout=30)
            assert response.status_code == 200 and response.json()["status"] == "ok"
            # past the head timeout every connection that sent no complete request is closed
            assert wait_for(lambda: all(closed_by_server(sock) for sock in idle + [trickling]), timeout_s=HEAD_TIMEOUT_S + LOADED_MACHINE_S)
            assert wait_for(lambda: open_fds(live.pid) <= baseline + 2), open_fds(live.pid)
            # a keep-alive client that does send requests is served throughout
            with httpx.Client(base_url=live.base_url, timeout=30) as client:
                for _ in range(3):
                    assert client.post("/v1/min-time", json={**SEED_003, "methods": ["uniform_scaling"]}).json()["methods"]["uniform_scaling"][
                        "duration"
                    ] == pytest.approx(2.4028, abs=1e-4)
            # 50 broken requests: uvicorn warns about each; the log says it once
            for _ in range(50):
                with socket.create_connection(("127.0.0.1", live.port)) as broken:
                    broken.sendall(b"NOT HTTP AT ALL\r\n\r\n")
                    broken.settimeout(5)
                    assert broken.recv(100).startswith(b"HTTP/1.1 400")
        finally:
            for sock in idle + [trickling]:
                sock.close()
        log = live.log_text()[log_before:]
        # logged once per cause, not per connection: a few lines for 300 idle sockets and 50 broken requests
        assert log.count("connection cap reached") == 1, log
        assert log.count("Invalid HTTP request received.") == 1, log
        assert len(log.encode()) < 4_000, log


def test_a_repeated_log_message_passes_once_per_window_with_a_count(monkeypatch):
    import logging

    from api import serving

    records = []
    target = logging.getLogger("planner-test-repeat")
    target.propagate = False
    handler = logging.Handler()
    handler.emit = records.append
    target.addHandler(handler)
    serving.limit_repeated_logs(("planner-test-repeat",))
    now = [1000.0]
    monkeypatch.setattr(serving.time, "monotonic", lambda: now[0])
    for _ in range(500):
        target.warning("accept failed on %s", "fd 13")
    target.warning("another cause")
    now[0] += serving.REPEAT_WINDOW_S + 1
    target.warning("accept failed on %s", "fd 14")
    assert [r.getMessage() for r in records] == [
        "accept failed on fd 13",
        "another cause",
        f"accept failed on fd 14 [499 more like this in the last {serving.REPEAT_WINDOW_S:g} s were not logged]",
    ]


def test_the_connection_cap_is_kept_below_the_open_file_limit():
    """With few file descriptors (400), the default cap (1000) is lowered below the limit at start, so a flood
    of idle connections never exhausts them: no failing accept, no traceback flood, /healthz answers."""
    open_files = 400
    with running_server("--log-level", "info", open_files=open_files) as live:
        cap, backlog = connection_budget(Settings(), open_files)
        assert (cap, backlog) == (72, 36)  # 400 - 256 reserved = 144: a quarter for the backlog, twice that kept free
        assert (
            f"PLANNER_MAX_CONNECTIONS=1000 and PLANNER_BACKLOG=1024 do not fit the open-file limit of {open_files}; {cap} and {backlog} are in force"
        ) in live.log_text()
        flood = []
        try:
            for _ in range(300):  # four times the cap in force
                flood.append(socket.create_connection(("127.0.0.1", live.port)))
            time.sleep(0.3)
            assert open_fds(live.pid) < open_files - 100
            response = httpx.get(f"{live.base_url}/healthz", timeout=5)
            assert response.status_code == 200 and response.json()["status"] == "ok"
        finally:
            for sock in flood:
                sock.close()
        log = live.log_text()
        assert "Too many open files" not in log and "out of system resource" not in log and "Traceback" not in log, log[-3000:]


def test_connection_settings_come_from_the_environment(monkeypatch):
    for variable, value in {
        "PLANNER_MAX_CONNECTIONS": "50",
        "PLANNER_TIMEOUT_REQUEST_HEAD_S": "2.5",
        "PLANNER_TIMEOUT_KEEP_ALIVE_S": "3",
        "PLANNER_MAX_HEADER_BYTES": "8192",
    }.items():
        monkeypatch.setenv(variable, value)
    settings = Settings()
    assert (settings.max_connections, settings.timeout_request_head_s, settings.timeout_keep_alive_s, settings.max_header_bytes) == (
        50,
        2.5,
        3.0,
        8192,
    )
    with pytest.raises(ValueError, match="PLANNER_MAX_CONNECTIONS must be >= 1, got 0"):
        Settings(max_connections=0)


ABANDONED = 6


def test_a_client_disconnect_cancels_its_worker_task():
    """Requests that sleep 600 s in a worker (slow by construction), abandoned: their tasks are cancelled, so the next
    request is served at once (a replacement's warm-up: seconds on a loaded machine), not after the deadline of 20 s that
    each abandoned one would otherwise hold the worker for."""
    deadline_s = 20.0
    head = b"POST %s?seconds=%g HTTP/1.1\r\nHost: test\r\nContent-Length: 0\r\n\r\n" % (SLEEP_ROUTE.encode(), SLEEP_PAST_ANY_DEADLINE_S)
    with running_server(env={"PLANNER_REQUEST_DEADLINE_S": str(deadline_s)}, sleep_route=True) as live:
        with httpx.Client(base_url=live.base_url, timeout=30) as client:
            size = client.get("/healthz").json()["solver_workers"]["size"]
            sockets = []
            for _ in range(ABANDONED):
                sock = socket.create_connection(("127.0.0.1", live.port))
                sock.sendall(head)
                sockets.append(sock)
            assert wait_for(lambda: client.get("/healthz").json()["solver_workers"]["busy"] == size)
            for sock in sockets:  # the clients give up, all at once
                sock.close()
            started = time.monotonic()
            answer = client.post(SLEEP_ROUTE, params={"seconds": 0})
            waited = time.monotonic() - started
            assert answer.status_code == 200 and answer.json() == {"slept_s": 0.0}, answer.text
            assert waited < deadline_s / 2  # not the 20 s (or more) the abandoned requests would have held the worker

            def back_to_strength() -> bool:  # the abandoned tasks are gone: none runs, none waits
                workers = client.get("/healthz").json()["solver_workers"]
                return (workers["alive"], workers["busy"], workers["warming"], workers["queued"]) == (size, 0, 0, 0)

            assert wait_for(back_to_strength)


def wait_for(condition, timeout_s: float = LOADED_MACHINE_S) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.05)
    return condition()
