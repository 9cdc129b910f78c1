"""A real Dask cluster for the tests and benchmarks: ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1.

The same commands a deployment runs (compose.yaml), from this environment's ``dask`` console script, each in
its own process group on free loopback ports, always stopped, even on failure. Workers run under their nanny
(the default), so a worker process killed by a test is restarted, as in production.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.live_server import free_loopback_port

REPOSITORY = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 120
STOP_TIMEOUT_S = 20


def dask_command() -> str:
    """The ``dask`` console script beside this interpreter (the one the image and compose.yaml run)."""
    beside = Path(sys.executable).parent / "dask"
    found = str(beside) if beside.exists() else shutil.which("dask")
    if found is None:
        raise RuntimeError("the dask console script is not installed (pip install distributed)")
    return found


@dataclass
class DaskCluster:
    address: str
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen] = field(default_factory=list)
    """The ``dask worker`` processes (each a nanny that runs and restarts one worker process)."""
    log_dir: str = ""

    def logs(self) -> str:
        """Everything the scheduler and the workers have logged so far."""
        parts = []
        for name in sorted(os.listdir(self.log_dir)):
            with open(os.path.join(self.log_dir, name), errors="replace") as handle:
                parts.append(f"--- {name}\n{handle.read()[-20000:]}")
        return "\n".join(parts)

    def worker_pids(self, client) -> dict[str, int]:
        """{worker address: PID of its worker process} (the process that runs the tasks, a nanny's child)."""
        return client.run(os.getpid)


def _start(command: list[str], log_path: str, env: dict) -> subprocess.Popen:
    log = open(log_path, "wb")  # noqa: SIM115 (the child keeps it; closed with the process)
    try:
        return subprocess.Popen(command, cwd=REPOSITORY, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    finally:
        log.close()


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=5)


@contextlib.contextmanager
def running_cluster(workers: int = 2, env: dict | None = None):
    """Start ``dask scheduler`` and ``workers`` x ``dask worker --nthreads 1`` on 127.0.0.1, wait until every worker
    has joined, yield a DaskCluster, always stop them all. ``env``: extra environment (e.g. DASK_* config)."""
    import distributed

    environment = {**os.environ, "PYTHONPATH": str(REPOSITORY), **(env or {})}
    log_dir = tempfile.mkdtemp(prefix="dask-cluster-logs-")
    scratch = tempfile.mkdtemp(prefix="dask-cluster-scratch-")
    port = free_loopback_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = dask_command()
    scheduler = _start(
        [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], os.path.join(log_dir, "scheduler.log"), environment
    )
    cluster = DaskCluster(address, scheduler, log_dir=log_dir)
    try:
        for index in range(workers):
            command = [dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"]
            command += ["--name", f"test-worker-{index}", "--local-directory", scratch, "--death-timeout", "60"]
            cluster.workers.append(_start(command, os.path.join(log_dir, f"worker-{index}.log"), environment))
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if scheduler.poll() is not None:
                raise RuntimeError(f"dask scheduler exited with {scheduler.returncode}:\n{cluster.logs()}")
            try:
                with distributed.Client(address, timeout=5) as client:
                    client.wait_for_workers(workers, timeout=max(1.0, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the cluster did not have {workers} workers after {START_TIMEOUT_S} s:\n{cluster.logs()}") from None
                time.sleep(0.2)
        yield cluster
    finally:
        for process in cluster.workers:
            _stop(process)
        _stop(scheduler)
        shutil.rmtree(scratch, ignore_errors=True)
        shutil.rmtree(log_dir, ignore_errors=True)
