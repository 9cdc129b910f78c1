"""Shared fixtures: an in-process client of the real app (lifespan run, so the solvers are warm)."""

from __future__ import annotations

import copy

import pytest
from fastapi.testclient import TestClient

from api.app import app


@pytest.fixture(scope="session")
def client():
    """TestClient of ``api.app:app``; server exceptions become 500 responses, as a client would see them."""
    with TestClient(app, raise_server_exceptions=False) as test_client:
        wait_until_warm(test_client)
        yield test_client


def wait_until_warm(entered: TestClient) -> None:
    """Block until the lifespan's background warm-up of an entered TestClient's app is done (/healthz 200 from then on)."""
    warm = entered.app.state.warm
    if warm is not None:
        entered.portal.call(warm.wait)


def without_solve_time(response: dict) -> dict:
    """A plan response with the one field that differs between two runs (the wall time) removed."""
    response = copy.deepcopy(response)
    response["solver"].pop("solve_time_s")
    return response
