"""Session set-up shared by every test.

- The compiled kernels are loaded before the first test (compiled once per machine, ~10 s, into numba's cache), so
  servers and solver workers the tests start load them from the cache instead of compiling under a test's timeout.
  Under pytest-xdist this runs in the controller first (the one compile), then in each worker (a cache load).
- The expensive shared things are session fixtures, made once per pytest process (once per xdist worker): ``client``
  (the real app and its solver pool), ``live_server`` (one ``planner serve`` subprocess) and ``dask_cluster`` (a
  scheduler and two workers). A test that needs other settings builds its own and says why.
- Scheduling under ``-n auto --dist loadgroup`` (pyproject's addopts; ``-n 0``: one process): the tests that share a
  fixture wider than a function run on one worker, so it is set up once (``xdist_group``: the ``live_server`` tests
  together, the ``dask_cluster`` tests together, the tests of a module that share one of its module fixtures
  together; a test's own ``xdist_group`` mark wins). Every other test is scheduled on its own. The ``slow`` tests are
  put first (in collection order among themselves), so no worker is left with a long one at the end.
- Markers (pyproject): ``cluster`` is put here on every test that uses ``dask_cluster``; ``browser``, ``slow`` and the
  ``cluster`` of tests that start clusters of their own are marked in their files.
"""

from __future__ import annotations

import os

import pytest

import planner

MAX_XDIST_WORKERS = 4
"""Cap of ``-n auto`` (pyproject's addopts): every worker starts its own session fixtures (a solver pool, a server, a
cluster: processes of their own), so more workers than this cost more in set-up than they save."""
SESSION_GROUPS = {"live_server": "live-server", "dask_cluster": "dask-cluster"}
"""{session fixture: xdist group}: every test that uses one of these runs on the same worker, so it is started once."""


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    planner.warm_up()


def pytest_xdist_auto_num_workers(config) -> int:
    """``-n auto``: one worker more than the CPUs this process may run on (its affinity), at most MAX_XDIST_WORKERS: many
    tests wait (a subprocess or server starting, a deadline by construction) and leave their CPU idle meanwhile. On 2
    cores, 3 workers: the suite in 379 s wall beside others' load, where 2 took 519 s; the timing-bound files
    (tests/api/test_admission.py, test_deadline.py, test_connections.py, ...) pass at 3 beside two CPU-bound processes."""
    return max(1, min(MAX_XDIST_WORKERS, len(os.sched_getaffinity(0)) + 1))


@pytest.hookimpl(tryfirst=True)  # before -m deselects: the cluster marks put here count
def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: the slow ones first, else as collected
    for item in items:
        if item.name != item.nodeid.rsplit("::", 1)[-1]:  # schemathesis's operations: one node id for all under pytest 9
            item._id = item.parent.id.child(item.name)  # (it sets the old _nodeid); xdist runs and reports tests by node id
        if "dask_cluster" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.cluster)
        if item.get_closest_marker("xdist_group") is None and (group := shared_fixture_group(item)) is not None:
            item.add_marker(pytest.mark.xdist_group(group))


def shared_fixture_group(item: pytest.Item) -> str | None:
    """The xdist group of a test that shares a fixture wider than a function: a session fixture of SESSION_GROUPS
    (its group), else a module fixture of the test's own module (the module's path), else None."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    for name in info.names_closure:
        if name in SESSION_GROUPS:
            return SESSION_GROUPS[name]
    module = item.nodeid.split("::", 1)[0]
    for name in info.names_closure:
        definitions = info.name2fixturedefs.get(name) or ()
        if any(d.scope == "module" and d.baseid == module for d in definitions):
            return module
    return None


@pytest.fixture(scope="session")
def client():
    """TestClient of ``api.app:app``, lifespan entered (solver pool started and warm); server exceptions become 500
    responses, as a client would see them. One for the whole session: its tests only send requests."""
    from fastapi.testclient import TestClient

    from api.app import app
    from tests.api.conftest import wait_until_warm

    with TestClient(app, raise_server_exceptions=False) as test_client:
        wait_until_warm(test_client)
        yield test_client


@pytest.fixture(scope="session")
def live_server():
    """``planner serve`` with the default settings on a free loopback port (tests.live_server.LiveServer), for the
    tests that talk to a real server and need nothing of their own."""
    from tests.live_server import running_server

    with running_server() as live:
        yield live


@pytest.fixture(scope="session")
def dask_cluster():
    """A ``dask scheduler`` and two ``dask worker --nthreads 1`` processes on 127.0.0.1 (tests.dask_cluster.DaskCluster)."""
    pytest.importorskip("distributed")
    from tests.dask_cluster import running_cluster

    with running_cluster(workers=2) as running:
        yield running
