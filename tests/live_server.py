"""``planner serve`` as a subprocess on a free loopback port, for the tests and benchmarks that talk to
the real server the way a client does. Loopback only; the server always stops, even on failure."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

REPOSITORY = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 60
SLEEP_ROUTE_SERVE = """
import sys

import api.app
from tests.held_batch import HELD_TASKS
from tests.slow_app import with_sleep_route

# one uvicorn process imports api.app:app from here: the object with the route; its solver workers hold batch chunks of
# 'hold-the-worker' items (HELD_TASKS)
with_sleep_route(api.app.app, HELD_TASKS)
from api.cli import main

sys.exit(main(sys.argv[1:]))
"""
"""``planner serve ARGS`` with ``POST /test-only/sleep`` added (tests.slow_app), and batch items whose id starts with
``tests.held_batch.HOLD_PREFIX`` holding their worker: ``python -c SLEEP_ROUTE_SERVE serve ...``."""


@dataclass(frozen=True)
class LiveServer:
    base_url: str
    port: int
    pid: int
    log_fd: int = -1
    """The server's stdout and stderr (a temporary file), for ``log_text``."""

    def log_text(self) -> str:
        """Everything the server has logged so far (read at an offset: the server's writes are not disturbed)."""
        size = os.fstat(self.log_fd).st_size
        return os.pread(self.log_fd, size, 0).decode(errors="replace")


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def running_server(
    *extra_args: str,
    env: dict | None = None,
    workers: int = 1,
    settle_s: float = 0.0,
    open_files: int | None = None,
    sleep_route: bool = False,
):
    """Start ``planner serve --workers N`` (``python -m api.cli serve``) on 127.0.0.1 in its own process group, wait for /healthz 200
    (then ``settle_s`` more, e.g. for every uvicorn worker to warm), yield a LiveServer, always stop it.

    open_files: the server's RLIMIT_NOFILE (soft and hard), to test how it copes with few file descriptors.
    sleep_route: add ``POST /test-only/sleep?seconds=S`` (tests.slow_app), a request slow by construction, and hold the batch
    items whose id starts with ``tests.held_batch.HOLD_PREFIX`` (tests.held_batch); one worker only."""
    if sleep_route and workers != 1:
        raise ValueError("sleep_route needs workers=1: more uvicorn workers import api.app afresh, without the route")
    port = free_loopback_port()
    log = tempfile.TemporaryFile()
    command = [
        sys.executable,
        *(["-c", SLEEP_ROUTE_SERVE] if sleep_route else ["-m", "api.cli"]),
        "serve",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--workers",
        str(workers),
        "--log-level",
        "warning",
        *extra_args,
    ]

    def limit_open_files() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_NOFILE, (open_files, open_files))

    process = subprocess.Popen(
        command,
        cwd=REPOSITORY,
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, **(env or {})},
        start_new_session=True,
        preexec_fn=limit_open_files if open_files is not None else None,
    )
    base_url = f"http://127.0.0.1:{port}"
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
        time.sleep(settle_s)
        yield LiveServer(base_url, port, process.pid, log.fileno())
    finally:
        if process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=5)
        log.close()
