"""The Dask cluster a batch runs on: a local one by default, or a scheduler's address, or a client given.

The local cluster is a scheduler in the caller's process (127.0.0.1, a free port, no dashboard) and one worker
command per core, ``python -m dask spec`` running a nanny and its one-thread worker process: started as commands,
not forked or spawned from the caller, so no worker re-imports the caller's ``__main__`` script.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from typing import Any

from ..errors import ClusterUnavailable
from .items import BLAS_ENVIRONMENT, prepare_process

WAIT_FOR_WORKERS_S = 60.0
"""Longest wait for a cluster to have at least one worker."""
CONNECT_TIMEOUT_S = 10.0
"""Longest wait to connect to a scheduler address."""
LOCAL_ALLOWED_FAILURES = 1
"""A local cluster's ``distributed.scheduler.allowed-failures``: a chunk whose worker died twice is split (see
``planner.batch.stream.stream_chunks``), so one item that kills its worker costs two worker restarts per split, not
four."""


def machine_workers() -> int:
    """Worker processes for a local cluster on this machine: one per usable core (CPU affinity and cgroup quotas
    included: ``dask.system.cpu_count``, else the cores this process may run on)."""
    try:
        from dask.system import cpu_count
    except ImportError:  # dask moved it: the cores this process may run on
        counter = getattr(os, "process_cpu_count", None)  # Python >= 3.13: affinity included
        if counter is not None:
            return max(1, counter() or 1)
        if hasattr(os, "sched_getaffinity"):
            return max(1, len(os.sched_getaffinity(0)))
        return max(1, os.cpu_count() or 1)
    return max(1, int(cpu_count()))


def _local_worker_class():
    """The worker of a local cluster: ``python -m dask spec`` running a nanny and its worker process, started as a
    command (not forked or spawned from this process), so it never re-imports the caller's ``__main__`` script
    and a script needs no ``if __name__ == "__main__":`` guard; the nanny restarts a worker process that dies."""
    import asyncio
    import json

    from distributed.deploy.subprocess import SubprocessWorker

    class LocalWorkerCommand(SubprocessWorker):
        async def _start(self) -> None:
            spec = json.dumps({"cls": "distributed.Nanny", "opts": self.worker_kwargs})
            environment = {**os.environ, **BLAS_ENVIRONMENT, "PYTHONPATH": os.pathsep.join(path for path in sys.path if path)}
            command = [sys.executable, "-m", "dask", "spec", self.scheduler, "--spec", spec]
            self.process = await asyncio.create_subprocess_exec(*command, env=environment, stdin=asyncio.subprocess.DEVNULL)

    return LocalWorkerCommand


def local_cluster(workers: int | None = None) -> Any:
    """A cluster on this machine: a scheduler in this process on 127.0.0.1 and ``workers`` worker commands (default
    ``machine_workers()``), one thread each, no dashboard; the caller closes it."""
    import logging

    import dask
    import distributed
    from distributed.deploy.spec import SpecCluster

    count = workers or machine_workers()
    options = {"nthreads": 1, "host": "127.0.0.1", "dashboard": False, "env": dict(BLAS_ENVIRONMENT), "silence_logs": logging.WARNING}
    options["death_timeout"] = WAIT_FOR_WORKERS_S
    worker = {"cls": _local_worker_class(), "options": {"worker_kwargs": options}}
    scheduler = {"cls": distributed.Scheduler, "options": {"host": "127.0.0.1", "port": 0, "dashboard": False, "dashboard_address": None}}
    settings = {"distributed.scheduler.allowed-failures": LOCAL_ALLOWED_FAILURES, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings):  # read when the scheduler starts, below
        return SpecCluster(
            scheduler=scheduler, workers=dict.fromkeys(range(count), worker), worker=worker, silence_logs=logging.WARNING, name="planner-batch"
        )


@contextlib.contextmanager
def connected(client: Any = None, *, workers: int | None = None, wait_s: float = WAIT_FOR_WORKERS_S) -> Iterator[Any]:
    """A ``distributed.Client`` for the duration: ``client=None`` starts a local cluster (``local_cluster``: a
    scheduler in this process and ``workers`` worker commands, default one per core) and closes it after; a
    scheduler address ("tcp://host:8786") connects to that cluster; a Client (or a cluster object) is used as it
    is. The workers are prepared (``prepare_process``) before use. Raises ClusterUnavailable when there is no
    worker."""
    import distributed

    owned: list[Any] = []
    expected_workers = 1
    try:
        if client is None:
            cluster = local_cluster(workers)
            expected_workers = len(cluster.worker_spec)  # its worker commands join while they start
            owned.append(cluster)
            client = distributed.Client(cluster)
            owned.append(client)
        elif isinstance(client, str):
            try:
                client = distributed.Client(client, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as error:
                raise ClusterUnavailable(
                    f"cannot reach the Dask scheduler at {client} ({error}); start one with `dask scheduler` and workers with `dask worker {client}`",
                    loc=("scheduler",),
                ) from None
            owned.append(client)
        elif not isinstance(client, distributed.Client):
            if not hasattr(client, "scheduler_address"):
                raise TypeError(f"client must be None, a scheduler address, a distributed.Client or a cluster, got {type(client).__name__}")
            client = distributed.Client(client)
            owned.append(client)
        if len(client.nthreads()) < expected_workers:
            try:
                client.wait_for_workers(expected_workers, timeout=wait_s)
            except TimeoutError:
                if not client.nthreads():  # (a local cluster with some of its workers up: they run the batch)
                    raise ClusterUnavailable(
                        f"the Dask scheduler at {client.scheduler.address} has no worker after {wait_s:g} s; start some with `dask worker {client.scheduler.address}`",
                        loc=("scheduler",),
                    ) from None
        client.run(prepare_process)
        yield client
    finally:
        for resource in reversed(owned):
            with contextlib.suppress(Exception):
                resource.close()
